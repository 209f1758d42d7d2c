"""The analytic null-space controller as a policy with the Stable-Baselines3 ``predict`` interface.

:class:`NullSpacePolicy` lets the baseline run wherever a trained SB3 model does (``evaluate_policy``, the
video script, comparison tables)::

    env = gym.make("RedundantAvoid-v0", scenario="moving_crossing")
    policy = NullSpacePolicy(env)
    action, _ = policy.predict(obs)

In ``residual`` mode the env already adds the controller's command, so the policy returns zeros; in
``joint_velocity`` mode it rebuilds the controller's inputs from the observation alone (through the
:class:`~redundant_avoid_env.observation.ObservationLayout`) and returns its normalized command, the env's
``info["controller_action"]`` up to the float32 rounding of the observation (~1e-5).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from redundant_avoid_env.config import EnvConfig, config_of
from redundant_avoid_env.controller import NullSpaceController

#: The env arguments of a policy that acts through the controller at full authority (``residual_scale = 2``: the
#: residual can replace the controller's command): the planner, the shield and the planner's demonstrations.
FULL_AUTHORITY_ENV_KWARGS: dict[str, object] = {"action_mode": "residual", "residual_scale": 2.0}

__all__ = ["NullSpacePolicy", "settings_of"]


def settings_of(env: Any) -> EnvConfig:
    """The :class:`~redundant_avoid_env.config.EnvConfig` of the ``RedundantAvoidEnv`` behind ``env``:
    :func:`redundant_avoid_env.config.config_of` (a config, an env, a wrapper, a Gymnasium or SB3 vector env)."""
    return config_of(env)


class NullSpacePolicy:
    """The env's own analytic controller, as a policy with SB3's ``predict`` signature.

    Args:
        env: a ``RedundantAvoidEnv``, a wrapped one, a Gymnasium ``VectorEnv``, an SB3 ``VecEnv`` or its
            :class:`~redundant_avoid_env.config.EnvConfig`; the policy takes from it the action mode, the arm, the
            controller settings, ``max_joint_speed`` and the observation layout. Only the settings are kept, not the
            env.

    Attributes:
        observation_space, action_space: the single-env spaces the policy reads and writes.
        action_mode: ``"residual"`` (actions are zeros) or ``"joint_velocity"`` (the controller's command).
    """

    def __init__(self, env: Any) -> None:
        settings = settings_of(env)
        self.settings = settings
        self.action_mode: str = settings.action_mode
        self.arm = settings.arm
        self.n_joints: int = settings.arm.n_joints
        self.n_obstacles: int = settings.n_obstacles
        self.max_joint_speed: float = settings.max_joint_speed
        self.controller = NullSpaceController(settings.arm, settings.controller_config)
        self.layout = settings.observation_layout
        self.obs_dim: int = self.layout.size
        self.action_space, self.observation_space = settings.spaces()

    def __repr__(self) -> str:
        return (f"NullSpacePolicy(action_mode={self.action_mode!r}, n_obstacles={self.n_obstacles}, "
                f"max_joint_speed={self.max_joint_speed})")

    # ------------------------------------------------------------------------------------------------------
    def predict(
        self,
        observation: ArrayLike,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """Action ``(n,)`` for one observation ``(obs_dim,)`` or ``(N, n)`` for a batch ``(N, obs_dim)``.

        ``state``, ``episode_start`` and ``deterministic`` exist for SB3 compatibility: the policy is
        stateless and deterministic; ``state`` is returned unchanged.
        """
        obs = self._validate(observation)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if self.action_mode == "residual":
            action = np.zeros((batch.shape[0], self.n_joints), dtype=np.float32)
        else:
            action = self.command(batch).astype(np.float32)
        return (action[0] if single else action), state

    def __call__(self, observation: ArrayLike) -> NDArray[np.float32]:
        """``predict(observation)[0]``."""
        return self.predict(observation)[0]

    def command(self, observations: NDArray[np.float64]) -> NDArray[np.float64]:
        """The controller's normalized command ``(N, n)`` in ``[-1, 1]`` for a batch of observations (either mode).

        This is what the env reports as ``info["controller_action"]``; in ``residual`` mode the observation
        carries it too (its ``controller_command`` block).
        """
        obs = np.asarray(observations, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(f"observations must have shape (N, {self.obs_dim}), got {obs.shape}")
        layout = self.layout
        q, goal = layout.joint_angles(obs), layout.goal(obs)
        centers, velocities, radii, active = layout.obstacles(obs)
        out = self.controller(q, goal, centers, radii, velocities, active)
        return np.clip(out.joint_velocity / self.max_joint_speed, -1.0, 1.0)

    def _validate(self, observation: ArrayLike) -> NDArray[np.float64]:
        if isinstance(observation, dict):
            raise ValueError("NullSpacePolicy expects a Box observation array, got a dict")
        try:
            obs = np.asarray(observation, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                f"observation must be an array of shape ({self.obs_dim},) or (N, {self.obs_dim}), got {observation!r}"
            ) from None
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.obs_dim:
            raise ValueError(
                f"observation must have shape ({self.obs_dim},) or (N, {self.obs_dim}) for action_mode="
                f"{self.action_mode!r} with n_obstacles={self.n_obstacles}, got {obs.shape}; build the policy from "
                "the env that produces the observations (NullSpacePolicy(env))"
            )
        if not np.all(np.isfinite(obs)):
            raise ValueError("observation must be finite (no NaN or inf); if it is normalized (VecNormalize), pass "
                             "the raw observation (VecNormalize.get_original_obs())")
        return obs
