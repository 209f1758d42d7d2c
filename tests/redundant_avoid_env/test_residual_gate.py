"""``residual_gate="lambda"``: the residual only acts where the controller's avoiding task does."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from oracle.envs import with_oracle_task

import redundant_avoid_env  # noqa: F401


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_gated_residual_is_the_controller_away_from_obstacles(backend):
    if True:
        gated = gym.make("RedundantAvoid-v0", action_mode="residual", residual_gate="lambda", scenario="free")
        plain = gym.make("RedundantAvoid-v0", action_mode="residual", scenario="free")
        if backend == "numpy":  # the oracle's numpy task
            with_oracle_task(gated), with_oracle_task(plain)
        first, _ = gated.reset(seed=0)
        second, _ = plain.reset(seed=0)
        rng = np.random.default_rng(0)
        for _ in range(30):
            first, *_ = gated.step(rng.uniform(-1, 1, 6).astype(np.float32))
            second, *_ = plain.step(np.zeros(6, np.float32))
        np.testing.assert_array_equal(first, second)


def test_gated_residual_acts_near_an_obstacle_and_matches_the_oracle():
    trajectories = {}
    for backend in ("numba", "numpy"):
        if True:
            env = gym.make("RedundantAvoid-v0", action_mode="residual", residual_gate="lambda", scenario="on_path")
            if backend == "numpy":
                with_oracle_task(env)
            env.reset(seed=0)
            rng = np.random.default_rng(0)
            steps = []
            for _ in range(100):
                obs, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
                steps.append(obs)
                if terminated or truncated:
                    break
            trajectories[backend] = np.array(steps)
    np.testing.assert_allclose(trajectories["numba"], trajectories["numpy"], atol=1e-6)
    plain = gym.make("RedundantAvoid-v0", action_mode="residual", scenario="on_path")
    plain.reset(seed=0)
    controller_only = [plain.step(np.zeros(6, np.float32))[0] for _ in range(len(trajectories["numpy"]))]
    assert not np.allclose(trajectories["numpy"], np.array(controller_only))  # the residual did act near it


def test_bad_gate_is_rejected():
    with pytest.raises(ValueError, match="residual_gate"):
        gym.make("RedundantAvoid-v0", residual_gate="always")
