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

import numpy as np
from numpy.typing import NDArray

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
        n_joints: the arm's joints (the observation's last ``n (n + 2)`` entries are the link features).
        residual_scale: the env's ``residual_scale`` (the action is the command change divided by it).
        margin: clearance the filter keeps one step ahead (world units), > 0.
        gain: multiplier of the correction, > 0.
    """

    def __init__(self, n_joints: int = 6, residual_scale: float = 0.5, margin: float = 0.4, gain: float = 1.0
                 ) -> None:
        for name, value in (("residual_scale", residual_scale), ("margin", margin), ("gain", gain)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if n_joints < 1:
            raise ValueError(f"n_joints must be >= 1, got {n_joints!r}")
        self.n_joints, self.residual_scale, self.margin, self.gain = n_joints, residual_scale, margin, gain

    def __call__(self, observation: NDArray[np.floating]) -> NDArray[np.float32]:
        obs = np.asarray(observation)
        n = self.n_joints
        size = n * (n + 2)
        if obs.ndim != 2 or obs.shape[1] <= size:
            raise ValueError(f"observations must have shape (N, obs_dim) with the {size} link features last "
                             f"(an env made with {ENV_KWARGS}), got {obs.shape}")
        features = obs[:, -size:].reshape(obs.shape[0], n, n + 2)
        change = look_ahead_correction(features, self.margin, self.gain)
        return np.clip(change / self.residual_scale, -1.0, 1.0).astype(np.float32)
