"""Tests of ``agents.policies.baseline.NullSpacePolicy``: it reproduces the env's controller from the observation
alone."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env  # noqa: F401  (registers RedundantAvoid-v0)
from agents import NullSpacePolicy
from agents.policies.baseline import settings_of

# float32 observations round angles and positions to ~1e-7 relative; the controller amplifies that a little.
ATOL = 1e-4


@pytest.fixture
def run_baseline(run_policy_episode: Any) -> Any:
    """``run_baseline(env, policy, seed, check_controller=False)``: one episode's last info; with
    ``check_controller`` assert each action equals that step's ``controller_action``."""
    def run(env: gym.Env, policy: NullSpacePolicy, seed: int, check_controller: bool = False) -> dict:
        def check(action: np.ndarray, info: dict) -> None:
            assert action.shape == env.action_space.shape and action.dtype == np.float32
            if check_controller:
                np.testing.assert_allclose(action, info["controller_action"], atol=ATOL, rtol=0)

        return run_policy_episode(env, lambda obs: policy.predict(obs)[0], seed, on_step=check)

    return run


@pytest.mark.parametrize("scenario", ["free", "arm_blocked", "on_path", "moving", "moving_crossing", "failure"])
def test_joint_velocity_action_is_the_controller_named(make_env: Any, run_baseline: Any, scenario: str) -> None:
    env = make_env(scenario=scenario)
    run_baseline(env, NullSpacePolicy(env), seed=0, check_controller=True)


@pytest.mark.parametrize("n_obstacles", [1, 3])
def test_joint_velocity_action_is_the_controller_random(make_env: Any, run_baseline: Any, n_obstacles: int) -> None:
    env = make_env(n_obstacles=n_obstacles, obstacle_speed_range=(0.05, 0.15))
    policy = NullSpacePolicy(env)
    for seed in range(3):
        run_baseline(env, policy, seed=seed, check_controller=True)


def test_batch_predict_equals_per_row_predict(make_env: Any) -> None:
    env = make_env(n_obstacles=2)
    policy = NullSpacePolicy(env)
    observations = np.stack([env.reset(seed=seed)[0] for seed in range(5)])
    batch, state = policy.predict(observations, state=None, episode_start=np.ones(5, dtype=bool))
    assert state is None
    assert batch.shape == (5, 6) and batch.dtype == np.float32
    rows = np.stack([policy.predict(row)[0] for row in observations])
    np.testing.assert_array_equal(batch, rows)
    assert np.any(batch != 0)


def test_residual_mode_returns_zeros(make_env: Any) -> None:
    env = make_env(scenario="moving_crossing", action_mode="residual")
    policy = NullSpacePolicy(env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == (6,) and action.dtype == np.float32
    np.testing.assert_array_equal(action, 0.0)
    batch, _ = policy.predict(np.stack([obs, obs]))
    assert batch.shape == (2, 6)
    np.testing.assert_array_equal(batch, 0.0)
    # The residual observation carries the controller command; the policy's reconstruction agrees with it.
    np.testing.assert_allclose(policy.command(obs[None])[0], obs[-6:], atol=ATOL)


def test_spaces_match_the_env(make_env: Any) -> None:
    for mode in ("joint_velocity", "residual"):
        env = make_env(action_mode=mode, n_obstacles=3)
        policy = NullSpacePolicy(env)
        assert policy.observation_space == env.observation_space
        assert policy.action_space == env.action_space


def test_settings_from_vector_envs(make_env: Any) -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    sb3 = VecNormalize(make_vec_env("RedundantAvoid-v0", n_envs=2, env_kwargs={"action_mode": "residual"}))
    assert NullSpacePolicy(sb3).action_mode == "residual"
    vector = gym.make_vec("RedundantAvoid-v0", num_envs=2, vectorization_mode="sync", n_obstacles=2)
    policy = NullSpacePolicy(vector)
    assert policy.n_obstacles == 2
    observations, _ = vector.reset(seed=0)
    actions, _ = policy.predict(observations)
    assert actions.shape == (2, 6)
    assert settings_of(make_env().unwrapped.settings) is not None
    from redundant_avoid_env.sb3 import RedundantAvoidSB3VecEnv

    ours = VecNormalize(RedundantAvoidSB3VecEnv(num_envs=2, link_lengths=(3.0,) * 4, action_mode="residual"))
    assert settings_of(ours).link_lengths == (3.0,) * 4 and NullSpacePolicy(ours).n_joints == 4
    native = gym.make_vec("RedundantAvoid-v0", num_envs=2, vectorization_mode="vector_entry_point", n_obstacles=3)
    assert NullSpacePolicy(native).n_obstacles == 3


def test_errors_tell_what_to_do(make_env: Any) -> None:
    env = make_env()
    policy = NullSpacePolicy(env)
    with pytest.raises(ValueError, match=r"shape \(30,\) or \(N, 30\)"):
        policy.predict(np.zeros(29))
    with pytest.raises(ValueError, match="finite"):
        policy.predict(np.full(30, np.nan))
    with pytest.raises(TypeError, match="RedundantAvoidEnv"):
        NullSpacePolicy(object())


def test_evaluate_policy_runs(make_env: Any) -> None:
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = make_env(scenario="moving")
    mean_reward, std_reward = evaluate_policy(NullSpacePolicy(env), Monitor(env), n_eval_episodes=5)
    assert np.isfinite(mean_reward) and std_reward == pytest.approx(0.0)  # a named scenario is deterministic


def test_success_counts_agree_between_modes(make_env: Any, run_baseline: Any) -> None:
    # joint_velocity + NullSpacePolicy and residual + zero actions run the same controller; the only difference is
    # that the former computes it from the float32 observation. Those ~1e-7 perturbations can, in principle, tip an
    # episode that ends right at the goal tolerance or the step limit, so allow one episode of 20 to differ.
    counts = {}
    for mode in ("joint_velocity", "residual"):
        env = make_env(action_mode=mode, n_obstacles=2)
        policy = NullSpacePolicy(env)
        counts[mode] = sum(bool(run_baseline(env, policy, seed=seed)["is_success"]) for seed in range(20))
    assert abs(counts["joint_velocity"] - counts["residual"]) <= 1, counts
    assert counts["residual"] > 0


@pytest.mark.parametrize("link_lengths", [(3.0,) * 4, (1.5,) * 8, (4.0, 3.0, 2.0)])
def test_other_arms(make_env: Any, run_baseline: Any, link_lengths: tuple) -> None:
    # No joint count is assumed: the policy reads the layout of the env it is given.
    env = make_env(link_lengths=link_lengths, n_obstacles=2, obstacle_speed_range=(0.05, 0.15))
    policy = NullSpacePolicy(env)
    assert policy.action_space.shape == (len(link_lengths),) and policy.observation_space == env.observation_space
    for seed in range(2):
        run_baseline(env, policy, seed=seed, check_controller=True)
    residual = make_env(link_lengths=link_lengths, action_mode="residual")
    obs, _ = residual.reset(seed=0)
    layout = residual.unwrapped.observation_layout
    np.testing.assert_allclose(NullSpacePolicy(residual).command(obs[None])[0], layout.controller_command(obs),
                               atol=ATOL)
