"""Any residual-mode policy under the predictive safety shield of :mod:`redundant_avoid_env.safety`.

The inner policy (the controller, a learned network) proposes a command; the shield predicts the obstacles a few
steps ahead by the env's own motion rule and replaces a proposal that would come within ``margin`` of one by the
closest command that does not. The shield needs the authority to apply any command, so the env runs at
``residual_scale = 2`` (:data:`ENV_KWARGS`), while the inner policy's action is read at its own scale
(``inner_residual_scale``, the one it was trained with).

* ``resolve_policy("shield")``: the null-space controller under the shield;
* a model trained with ``train_ppo.py --shield`` records its shield settings in ``config.json`` and is always
  deployed under the shield (:func:`agents.policies.registry.resolve_policy` wraps it);
* :class:`~agents.policies.shield_vec_env.ShieldedVecEnv` puts the shield into a Stable-Baselines3 VecEnv, so PPO
  learns the residual with the shield in the loop (its own module: only it needs Stable-Baselines3 and torch).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.policies.baseline import FULL_AUTHORITY_ENV_KWARGS as ENV_KWARGS
from redundant_avoid_env import validation
from redundant_avoid_env.arrays import clip, norm_last
from redundant_avoid_env.config import config_of
from redundant_avoid_env.safety import candidate_spread, shield_commands

__all__ = ["ENV_KWARGS", "ShieldConfig", "ShieldedPolicy", "shield_state"]

#: The env arguments the shield acts under: full authority over the controller's command.
#: What the inner policy's action means (see :class:`ShieldConfig`).
INNER_OUTPUTS = ("residual", "command")


@dataclass(frozen=True)
class ShieldConfig:
    """Settings of the shield (see :mod:`redundant_avoid_env.safety`).

    Attributes:
        horizon: env steps the obstacles are predicted ahead, 1–50.
        margin: clearance a command must keep over the horizon (world units), >= 0.
        slope: clearance allowance per step of look-ahead (far steps count less), >= 0.
        n_commands: size of the fixed spread of candidate commands, 8–1024.
        seed: seed of that spread.
        inner_residual_scale: scale of the inner policy's residual action (the one it was trained with), > 0.
        inner_output: ``"residual"`` (the inner policy's action is a residual on the controller's command, at
            ``inner_residual_scale``) or ``"command"`` (its action is the normalized joint command itself, a
            direct policy that reads the residual-mode observation).
    """

    horizon: int = 8
    margin: float = 0.3
    slope: float = 0.05
    n_commands: int = 48
    seed: int = 0
    inner_residual_scale: float = 0.5
    inner_output: str = "residual"

    def __post_init__(self) -> None:
        if self.inner_output not in INNER_OUTPUTS:
            raise ValueError(f"inner_output must be one of {INNER_OUTPUTS}, got {self.inner_output!r}")
        # Stored as plain ints and floats (numpy scalars in, JSON-able settings out), as EnvConfig does.
        for name, low, high in (("horizon", 1, 50), ("n_commands", 8, 1024), ("seed", 0, 2**32 - 1)):
            object.__setattr__(self, name, validation.integer_in_range(name, getattr(self, name), low, high))
        for name, zero_allowed in (("margin", True), ("slope", True), ("inner_residual_scale", False)):
            object.__setattr__(self, name, validation.number_in_range(name, getattr(self, name), 0.0,
                                                                      low_inclusive=zero_allowed))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ShieldConfig:
        """From a ``config.json``'s ``"shield"`` entry; unknown keys are a ``ValueError``."""
        return validation.dataclass_from_dict(cls, values, "shield settings")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def shield_state(env: Any, config: ShieldConfig, spread: NDArray[np.float64], q: NDArray[np.float64],
                 proposal: NDArray[np.floating], fallback: NDArray[np.float64], centers: NDArray[np.float64],
                 velocities: NDArray[np.float64], radii: NDArray[np.float64], active: NDArray[np.bool_]
                 ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`~redundant_avoid_env.safety.shield_commands` on a batch's present state, under the env settings
    ``env`` (an :class:`~redundant_avoid_env.config.EnvConfig`) and ``config``: ``(applied normalized commands
    (N, n), replaced (N,))``. ``fallback`` is the controller's goal command, ``spread`` the candidate spread
    (:func:`~redundant_avoid_env.safety.candidate_spread`). The one application of the shield, for
    :class:`ShieldedPolicy` (state read from observations) and the shield-executed route-choice labels (state read
    from the task)."""
    radii = np.where(active, radii, 0.0)
    # The env bounces an obstacle off a disc min(r + base_keepout, start distance) around the base; from the
    # present state the start distance is unknown, so the present distance stands in for it.
    keepout = np.where(active, np.minimum(radii + env.base_keepout, norm_last(centers)),
                       0.0) if env.base_keepout > 0 else np.zeros_like(radii)
    return shield_commands(q, proposal, fallback, centers, velocities, radii, active, keepout,
                           np.asarray(env.link_lengths), env.max_joint_speed, env.workspace_half_width, spread,
                           config.horizon, config.margin, config.slope)


class ShieldedPolicy:
    """``predict(observations (N, obs_dim)) -> actions (N, n)`` of ``inner`` under the shield.

    Args:
        env: the (vector) env or :class:`~redundant_avoid_env.config.EnvConfig` the observations come from; it
            must be in residual mode (:data:`ENV_KWARGS` gives the shield full authority).
        inner: the proposing policy (observations -> residual actions at ``config.inner_residual_scale``);
            ``None``: the controller's own command.
        config: the shield's settings.
    """

    def __init__(self, env: Any, inner: Callable[[NDArray[np.float32]], NDArray[np.float32]] | None = None,
                 config: ShieldConfig | None = None) -> None:
        env_config = config_of(env)
        if env_config.action_mode != "residual":
            raise ValueError(f"the shield acts in action_mode='residual', got {env_config.action_mode!r}")
        self.config = config or ShieldConfig()
        self.env_config = env_config
        self.layout = env_config.observation_layout
        self.inner = inner
        self.spread = candidate_spread(self.layout.n_joints, self.config.n_commands, self.config.seed)
        self.steps = 0
        self.replaced = 0

    def proposal(self, observation: NDArray[np.floating]) -> NDArray[np.float64]:
        """The inner policy's normalized command ``(N, n)``."""
        return self._proposal(observation, self.layout.controller_command(observation))

    def _proposal(self, observation: NDArray[np.floating], command: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.inner is None:
            return command
        action = np.asarray(self.inner(observation), dtype=np.float64)
        if action.shape != command.shape:
            raise ValueError(f"the inner policy gave actions of shape {action.shape}, expected {command.shape}")
        if self.config.inner_output == "command":
            return clip(action, -1.0, 1.0)
        return clip(command + self.config.inner_residual_scale * clip(action, -1.0, 1.0), -1.0, 1.0)

    def shielded_action(self, observation: NDArray[np.floating], proposal: NDArray[np.floating]
                        ) -> NDArray[np.float32]:
        """The env's residual action that applies the shielded ``proposal`` (normalized commands ``(N, n)``)."""
        obs = self._checked(observation)
        return self._shielded(obs, proposal, self.layout.controller_command(obs))

    def _shielded(self, obs: NDArray[np.float64], proposal: NDArray[np.floating], command: NDArray[np.float64]
                  ) -> NDArray[np.float32]:
        layout, env = self.layout, self.env_config
        slots = layout.obstacles(obs)
        applied, replaced = shield_state(env, self.config, self.spread, layout.joint_angles(obs), proposal, command,
                                         slots.centers, slots.velocities, slots.radii, slots.active)
        self.steps += obs.shape[0]
        self.replaced += int(replaced.sum())
        return clip((applied - command) / env.residual_scale, -1.0, 1.0).astype(np.float32)

    def _checked(self, observation: NDArray[np.floating]) -> NDArray[np.float64]:
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != self.layout.size or not np.isfinite(obs).all():
            raise ValueError(f"observations must be a finite (N, {self.layout.size}) array, got shape {obs.shape}")
        return obs

    def __call__(self, observation: NDArray[np.floating]) -> NDArray[np.float32]:
        obs = self._checked(observation)  # checked once, and the controller's command read once
        command = self.layout.controller_command(obs)
        return self._shielded(obs, self._proposal(obs, command), command)
