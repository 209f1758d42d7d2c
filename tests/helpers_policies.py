"""A policy used by tests to check that one ``register_policy`` line reaches every front end."""

from __future__ import annotations

import numpy as np

from agents.baseline import NullSpacePolicy


class HalfSpeedPolicy:
    """The analytic controller at half its command (joint_velocity mode), built from the env like any factory."""

    def __init__(self, env) -> None:
        self.inner = NullSpacePolicy(env)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return 0.5 * self.inner(observation)
