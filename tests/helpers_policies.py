"""A policy used by tests to check that one ``register_policy`` line reaches every front end."""

from __future__ import annotations

import numpy as np

from agents.policies.baseline import NullSpacePolicy


class HalfSpeedPolicy:
    """The analytic controller at half its command (joint_velocity mode), built from the env like any factory."""

    def __init__(self, env) -> None:
        self.inner = NullSpacePolicy(env)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return 0.5 * self.inner(observation)


class CountingPolicy:
    """Zero residuals, counting the episode starts the harness reports (a stand-in for a planner)."""

    instances: list = []

    def __init__(self, env) -> None:
        self.n_joints = env.single_action_space.shape[-1] if hasattr(env, "single_action_space") \
            else env.action_space.shape[-1]
        self.starts: list[np.ndarray] = []
        CountingPolicy.instances.append(self)

    def episode_start(self, mask: np.ndarray) -> None:
        self.starts.append(np.array(mask))

    def predict(self, observation, deterministic=True):
        return np.zeros((len(observation), self.n_joints), np.float32), None
