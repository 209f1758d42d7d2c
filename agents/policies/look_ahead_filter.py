"""A hand-written one-step safety filter on the ``link_features`` observation: the analytic reference for what a
learned residual could do with the same information.

For each link ``i`` the observation carries ``p_i``, its clearance one step ahead under the controller's command,
and ``g_i = ∂d_i/∂c``, its clearance change per unit of normalized command. Where ``p_i`` falls short of a
margin, the minimum-norm command change that closes the shortfall to first order is
``Δc_i = (margin − p_i)₊ g_i / |g_i|²``; the filter adds ``gain · Σ_i Δc_i`` (as a residual action, divided by
``residual_scale`` and clipped). It is meant for ``action_mode="residual"``, ``link_features=True`` and
``residual_gate="look_ahead"`` (:data:`ENV_KWARGS`), which is how ``resolve_policy("look_ahead_filter")`` runs it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from redundant_avoid_env.config import EnvConfig, config_of
from redundant_avoid_env.observation import ObservationLayout

__all__ = ["ENV_KWARGS", "look_ahead_correction", "LookAheadFilterPolicy"]

#: The env arguments the filter reads its observation under.
ENV_KWARGS = {"action_mode": "residual", "link_features": True, "residual_gate": "look_ahead"}


def look_ahead_correction(link_features: NDArray[np.floating], margin: float = 0.4, gain: float = 1.0
                          ) -> NDArray[np.float64]:
    """``(N, n)`` normalized command change from ``link_features (N, n, n + 2)`` (see the module docstring)."""
    features = np.asarray(link_features, dtype=np.float64)
    if features.ndim != 3 or features.shape[2] != features.shape[1] + 2:
        raise ValueError(f"link_features must have shape (N, n, n + 2), got {features.shape}")
    n = features.shape[1]
    gradient, ahead = features[..., :n], features[..., n + 1]
    shortfall = np.maximum(margin - ahead, 0.0)
    norm2 = np.sum(gradient * gradient, axis=-1)
    # A link no joint can move (zero gradient) gets no correction rather than a division by zero.
    step = np.where(norm2 > 1e-12, shortfall / np.maximum(norm2, 1e-12), 0.0)
    return gain * np.sum(step[..., None] * gradient, axis=1)


class LookAheadFilterPolicy:
    """:func:`look_ahead_correction` as a batched policy on observations of an env made with :data:`ENV_KWARGS`.

    Args:
        env: what the observations come from: an env, a wrapper, a vector env, an
            :class:`~redundant_avoid_env.config.EnvConfig` (anything :func:`~redundant_avoid_env.config.config_of`
            takes) or an :class:`~redundant_avoid_env.observation.ObservationLayout`; ``None``: the default env
            with :data:`ENV_KWARGS`. It must have ``link_features=True``.
        residual_scale: the env's ``residual_scale`` (the action is the command change divided by it); ``None``:
            the env's (0.5 for a layout or ``None``).
        margin: clearance the filter keeps one step ahead (world units), > 0.
        gain: multiplier of the correction, > 0.
    """

    def __init__(self, env: Any = None, residual_scale: float | None = None, margin: float = 0.4,
                 gain: float = 1.0) -> None:
        config = None
        if isinstance(env, ObservationLayout):
            layout = env
        else:
            config = EnvConfig(**ENV_KWARGS) if env is None else config_of(env)
            layout = config.observation_layout
        if residual_scale is None:
            residual_scale = config.residual_scale if config is not None else EnvConfig.residual_scale
        for name, value in (("residual_scale", residual_scale), ("margin", margin), ("gain", gain)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not layout.link_features:
            raise ValueError(f"LookAheadFilterPolicy reads the link features: make the env with {ENV_KWARGS}")
        self.layout = layout
        self.n_joints = layout.n_joints
        self.residual_scale, self.margin, self.gain = float(residual_scale), margin, gain

    def __call__(self, observation: NDArray[np.floating]) -> NDArray[np.float32]:
        obs = np.asarray(observation)
        if obs.ndim != 2 or obs.shape[1] != self.layout.size:
            raise ValueError(f"observations must have shape (N, {self.layout.size}) (an env made with {ENV_KWARGS} "
                             f"and this arm and obstacle count), got {obs.shape}")
        change = look_ahead_correction(self.layout.link_feature_blocks(obs), self.margin, self.gain)
        return np.clip(change / self.residual_scale, -1.0, 1.0).astype(np.float32)
