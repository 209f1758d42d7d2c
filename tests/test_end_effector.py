"""The ``end_effector`` action mode: a Cartesian end-effector velocity resolved by the damped pseudo-inverse of the
jacobian, scaled so that no joint exceeds ``max_joint_speed``; the same numbers in the single and the vector env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env  # noqa: F401
from redundant_avoid_env.end_effector import end_effector_command
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv


def test_action_space_and_default_speed() -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="end_effector")
    assert env.action_space.shape == (2,)
    assert env.unwrapped.config.max_ee_speed == 0.5


@pytest.mark.parametrize("bad", [0.0, -0.1, 5.5, float("nan"), "0.5", True])
def test_max_ee_speed_range_is_checked(bad: object) -> None:
    with pytest.raises(ValueError, match="max_ee_speed"):
        gym.make("RedundantAvoid-v0", action_mode="end_effector", max_ee_speed=bad)


def test_end_effector_moves_as_commanded_and_joints_stay_within_their_limit() -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="end_effector", max_ee_speed=0.05)
    env.reset(seed=3)
    task = env.unwrapped.task
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = rng.uniform(-1, 1, 2)
        ee, q = task.positions[0, -1].copy(), task.q[0].copy()
        env.step(action)
        moved = task.positions[0, -1] - ee
        step_q = np.angle(np.exp(1j * (task.q[0] - q)))
        assert np.max(np.abs(step_q)) <= 0.2 + 1e-9
        # A small step: the end-effector follows the commanded velocity to first order (damping 0.05 shortens it).
        commanded = 0.05 * action
        assert moved @ commanded / (np.linalg.norm(moved) * np.linalg.norm(commanded)) > 0.99
        assert 0.8 < np.linalg.norm(moved) / np.linalg.norm(commanded) < 1.05


def test_large_commands_are_scaled_as_a_whole() -> None:
    pos = np.zeros((1, 7, 2))
    pos[0, :, 1] = np.arange(7) * 2.0  # stretched along +y: a sideways step needs the base joints most
    command = end_effector_command(pos, np.array([[1.0, 0.0]]), 5.0, 0.05, 0.05)
    assert np.isclose(np.max(np.abs(command)), 1.0)
    small = end_effector_command(pos, np.array([[0.01, 0.0]]), 5.0, 0.05, 0.05)
    assert np.allclose(command / np.max(np.abs(command)), small / np.max(np.abs(small)))


def test_single_and_vector_env_agree() -> None:
    venv = RedundantAvoidVectorEnv(3, action_mode="end_effector")
    obs_v, _ = venv.reset(seed=10)
    singles = [gym.make("RedundantAvoid-v0", action_mode="end_effector") for _ in range(3)]
    obs_s = [env.reset(seed=10 + i)[0] for i, env in enumerate(singles)]
    rng = np.random.default_rng(1)
    for _ in range(15):
        actions = rng.uniform(-1, 1, (3, 2))
        obs_v, reward_v, *_ = venv.step(actions)
        for i, env in enumerate(singles):
            obs, reward, *_ = env.step(actions[i])
            np.testing.assert_allclose(obs, obs_v[i], atol=1e-6)
            assert np.isclose(reward, reward_v[i])


def test_bad_action_shape_is_refused_and_changes_nothing() -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="end_effector")
    env.reset(seed=0)
    q = env.unwrapped.task.q.copy()
    for bad in (np.zeros(6), np.zeros(3), np.zeros(8), np.array([np.nan, 0.0])):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    assert np.array_equal(env.unwrapped.task.q, q)


def test_straight_line_policy_reaches_level_0() -> None:
    """The scripted straight line to the goal (no avoidance) reaches nearly every level-0 goal: what end-effector
    control gives for free (it collides in a few per cent of the episodes, which a learner must avoid)."""
    venv = RedundantAvoidVectorEnv(100, action_mode="end_effector")
    obs, _ = venv.reset(seed=5000)
    layout = venv.config.observation_layout
    reached = np.zeros(100, dtype=bool)
    done = np.zeros(100, dtype=bool)
    for _ in range(60):
        offset = layout.block(obs, "goal_offset") * layout.reach / 0.5
        obs, _, terminated, truncated, info = venv.step(offset / np.maximum(1.0, np.abs(offset).max(1, keepdims=True)))
        reached |= ~done & info["goal_reached"]
        done |= terminated | truncated
    assert reached.mean() > 0.95
