"""The ``end_effector`` action mode: a Cartesian end-effector velocity resolved by the damped pseudo-inverse of the
jacobian, scaled so that no joint exceeds ``max_joint_speed``; the same numbers in the single and the vector env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env  # noqa: F401
from redundant_avoid_env.arm import PlanarArm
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


def _single_and_vector_env_agree(mode: str, n_envs: int, seed: int, steps: int) -> list[gym.Env]:
    """Steps a vector env and ``n_envs`` single envs (seeds ``seed + i``) with the same random actions, asserting
    the same observations and rewards; returns the single envs."""
    venv = RedundantAvoidVectorEnv(n_envs, action_mode=mode)
    obs_v, _ = venv.reset(seed=seed)
    singles = [gym.make("RedundantAvoid-v0", action_mode=mode) for _ in range(n_envs)]
    obs_s = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_allclose(np.array(obs_s), obs_v, atol=1e-6)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (n_envs, venv.single_action_space.shape[0]))
        obs_v, reward_v, *_ = venv.step(actions)
        for i, env in enumerate(singles):
            obs, reward, *_ = env.step(actions[i])
            np.testing.assert_allclose(obs, obs_v[i], atol=1e-6)
            assert np.isclose(reward, reward_v[i])
    return singles


def test_single_and_vector_env_agree() -> None:
    _single_and_vector_env_agree("end_effector", 3, 10, 15)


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


# ----------------------------------------------------------------------------------------------------------------
# end_effector_null_space: the end-effector velocity plus a joint velocity through I − J⁺J, with lower priority.

BENT = np.array([[0.3, -0.5, 0.7, -0.4, 0.6, -0.2]])  # a bent arm: both the end-effector and the null space have room


def _bent_arm() -> tuple[np.ndarray, np.ndarray]:
    """Joint positions ``(1, 7, 2)`` of the bent arm and its end-effector jacobian ``(2, 6)``."""
    arm = PlanarArm()
    return arm.joint_positions_batch(BENT), arm.jacobian_batch(BENT)[0]


def test_null_space_action_space_and_zero_null_part_is_the_end_effector_mode() -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="end_effector_null_space")
    assert env.action_space.shape == (8,)
    plain = gym.make("RedundantAvoid-v0", action_mode="end_effector")
    obs, _ = env.reset(seed=4)
    obs_plain, _ = plain.reset(seed=4)
    rng = np.random.default_rng(2)
    for _ in range(10):
        action = rng.uniform(-1, 1, 2)
        obs, reward, *_ = env.step(np.concatenate([action, np.zeros(6)]))
        obs_plain, reward_plain, *_ = plain.step(action)
        assert np.array_equal(obs, obs_plain) and reward == reward_plain


def test_null_space_part_leaves_the_end_effector_in_place_to_first_order() -> None:
    pos, jac = _bent_arm()
    z = np.array([[0.0, 0.0, 1.0, -1.0, 0.5, 1.0, -0.5, 0.2]])
    command = end_effector_command(pos, z, 0.5, 0.2, 1e-3)
    assert np.max(np.abs(command)) > 0.1  # the links move
    ee_velocity = jac @ (0.2 * command[0])
    assert np.linalg.norm(ee_velocity) < 1e-3 * np.linalg.norm(0.2 * command[0]) * 12
    # It is the projection of z: (I − J⁺J) z with the undamped pseudo-inverse, to the damping's order.
    projector = np.eye(6) - np.linalg.pinv(jac) @ jac
    expected = projector @ (0.2 * z[0, 2:])
    scale = min(1.0, 0.2 / np.max(np.abs(expected)))
    np.testing.assert_allclose(0.2 * command[0], scale * expected, atol=1e-4)


def test_end_effector_part_has_priority_and_joints_stay_within_their_limit() -> None:
    pos, jac = _bent_arm()
    rng = np.random.default_rng(3)
    for _ in range(200):
        action = rng.uniform(-1.5, 1.5, (1, 8))
        command = end_effector_command(pos, action, 0.5, 0.2, 0.05)
        primary = end_effector_command(pos, action[:, :2], 0.5, 0.2, 0.05)
        assert np.max(np.abs(command)) <= 1.0 + 1e-12
        # The null-space part changes nothing along the jacobian: the end-effector velocity is the primary one's
        # (up to the damping's residual J (I − J⁺J) z, small next to the null-space motion itself).
        diff = jac @ (command[0] - primary[0])
        assert np.linalg.norm(diff) <= 0.05 * np.linalg.norm(command[0] - primary[0]) * 12 + 1e-12


def test_null_space_mode_single_and_vector_env_agree_and_bad_actions_change_nothing() -> None:
    env = _single_and_vector_env_agree("end_effector_null_space", 2, 20, 10)[0]
    q = env.unwrapped.task.q.copy()
    for bad in (np.zeros(2), np.zeros(6), np.array([np.nan] + [0.0] * 7)):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    assert np.array_equal(env.unwrapped.task.q, q)
