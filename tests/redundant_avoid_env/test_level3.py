"""Level 3 (``RedundantAvoidLevel3-v0``, the ``drift`` protocol): registration, reproducibility, the sampler's
properties and its refusals."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env
from redundant_avoid_env import LEVELS, PlanarArm
from redundant_avoid_env.arm import clearances_batch, joint_positions_batch
from redundant_avoid_env.config import scenario_name
from redundant_avoid_env.scenarios.drift import DRIFT_SPEED_RANGE, DriftSampling, sample_drift_instance
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

LEVEL3 = "RedundantAvoidLevel3-v0"
ARM = PlanarArm()


def _instances(sampling: DriftSampling, seed: int, count: int) -> list:
    rng = np.random.default_rng(seed)
    return [sample_drift_instance(rng, ARM, sampling)[0] for _ in range(count)]


def _route_lines(q0: np.ndarray, goal: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The trap rules' three lines (start, end): base-goal, end-effector-goal, middle joint to the base-goal line."""
    positions = joint_positions_batch(q0[None], ARM.link_lengths)[0]
    axis = goal / np.linalg.norm(goal)
    middle = positions[ARM.n_joints // 2]
    return [(np.zeros(2), goal), (positions[-1], goal), (middle, axis * float(middle @ axis))]


def _offsets(center: np.ndarray, lines: list) -> list[tuple[float, float, np.ndarray]]:
    """Per line: how far along it (fraction) the centre's foot is, its signed offset off it, and the unit normal."""
    out = []
    for start, end in lines:
        line = end - start
        length = float(np.linalg.norm(line))
        normal = np.array([-line[1], line[0]]) / length
        out.append((float((center - start) @ line) / length**2, float((center - start) @ normal), normal))
    return out


def test_level3_is_registered_with_its_arguments():
    level = LEVELS[LEVEL3]
    assert level.level == 3 and level.max_episode_steps == 200
    assert level.kwargs == {"scenario": "drift", "n_obstacles": 3, "obstacle_speed_range": DRIFT_SPEED_RANGE,
                            "base_keepout": 2.0}
    spec = gym.spec(LEVEL3)
    assert spec.reward_threshold == level.reward_threshold == redundant_avoid_env.LEVEL3_REWARD_THRESHOLD
    env = gym.make(LEVEL3)
    _, info = env.reset(seed=0)
    assert scenario_name(info["scenario"]) == "drift"
    assert env.unwrapped.config.scenario == "drift"
    assert env.unwrapped.config.n_obstacles == 3 and env.unwrapped.config.base_keepout == 2.0
    env.close()


def test_level3_episodes_are_reproducible_under_a_seed():
    def rollout(seed: int) -> tuple[np.ndarray, list]:
        env = gym.make(LEVEL3, action_mode="residual")
        observation, _ = env.reset(seed=seed)
        trace = [observation]
        env.action_space.seed(seed)
        for _ in range(30):
            observation, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            trace.append(np.append(observation, reward))
            if terminated or truncated:
                observation, _ = env.reset()
                trace.append(observation)
        env.close()
        return np.concatenate(trace), [trace[0]]

    first, _ = rollout(11)
    again, _ = rollout(11)
    other, _ = rollout(12)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first[:50], other[:50])


def test_vector_env_rows_are_the_single_env_episodes():
    venv = RedundantAvoidVectorEnv(num_envs=3, **LEVELS[LEVEL3].kwargs)
    venv.reset(seed=40)
    env = gym.make(LEVEL3)
    for i in range(3):
        env.reset(seed=40 + i)
        np.testing.assert_array_equal(venv.task.centers[i], env.unwrapped.task.centers[0])
        np.testing.assert_array_equal(venv.task.q[i], env.unwrapped.task.q[0])
    venv.close()
    env.close()


def test_sampler_puts_the_trap_in_the_way_and_drifters_across_their_lines():
    sampling = DriftSampling()
    for instance in _instances(sampling, 3, 300):
        lines = _route_lines(instance.q0, instance.goal)
        # The trap: on one of the lines (between 0.3 and 0.75 of it), at most lateral_offset off it.
        assert any(0.3 - 1e-9 <= f <= 0.75 + 1e-9 and abs(d) <= sampling.lateral_offset + 1e-9
                   for f, d, _ in _offsets(instance.centers[0], lines))
        assert sampling.trap_radius_range[0] <= instance.radii[0] <= sampling.trap_radius_range[1]
        # A drifter: near one of the lines and heading towards it (then across), within heading_spread of its
        # normal.
        for center, velocity in zip(instance.centers[1:], instance.velocities[1:], strict=True):
            heading = velocity / np.linalg.norm(velocity)
            assert any(
                0.3 - 1e-9 <= f <= 0.75 + 1e-9 and abs(d) <= sampling.drift_offset + 1e-9
                and math.acos(np.clip(heading @ (-normal if d > 0 else normal), -1, 1))
                <= sampling.heading_spread + 1e-9
                for f, d, normal in _offsets(center, lines))
        np.testing.assert_array_equal(instance.radii[1:], sampling.radius)


def test_sampler_speeds_in_range_and_start_collision_free():
    sampling = DriftSampling(speed_range=(0.01, 0.02), trap_speed_range=(0.0, 0.005))
    for instance in _instances(sampling, 4, 300):
        speeds = np.linalg.norm(instance.velocities, axis=-1)
        assert 0.0 <= speeds[0] <= 0.005 + 1e-12
        assert np.all((speeds[1:] >= 0.01 - 1e-12) & (speeds[1:] <= 0.02 + 1e-12))
        positions = joint_positions_batch(instance.q0[None], ARM.link_lengths)
        clearance = clearances_batch(positions, instance.centers[None], instance.radii[None])
        assert clearance.min() >= sampling.start_clearance
        goal_distance = np.linalg.norm(instance.goal)
        assert ARM.inner_reach + sampling.goal_margin <= goal_distance <= ARM.reach - sampling.goal_margin
        assert np.all(np.linalg.norm(instance.centers - instance.goal, axis=-1) - instance.radii >= 0.5)
        assert np.all(np.linalg.norm(instance.centers, axis=-1) - instance.radii >= 0.5)


def test_sampler_is_seeded_and_the_env_draws_from_np_random():
    a = _instances(DriftSampling(), 5, 5)
    b = _instances(DriftSampling(), 5, 5)
    c = _instances(DriftSampling(), 6, 5)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.centers, y.centers)
        np.testing.assert_array_equal(x.velocities, y.velocities)
    assert not np.array_equal(a[0].centers, c[0].centers)
    env = gym.make(LEVEL3)
    env.reset(seed=5)
    np.testing.assert_array_equal(env.unwrapped.task.centers[0], a[0].centers)
    env.close()


@pytest.mark.parametrize("bad", [
    {"n_obstacles": 0}, {"n_obstacles": 9}, {"n_obstacles": 2.5}, {"speed_range": (0.03, 0.01)},
    {"speed_range": (-0.1, 0.1)}, {"trap_speed_range": (0.0, 2.0)}, {"trap_radius_range": (0.0, 1.0)},
    {"radius": 0.0}, {"heading_spread": -0.1}, {"heading_spread": 2.0}, {"drift_offset": -1.0},
    {"start_clearance": float("nan")}, {"max_attempts": 0},
])
def test_bad_sampling_settings_raise_value_error_naming_them(bad):
    (name,) = bad
    with pytest.raises(ValueError, match=name):
        DriftSampling(**bad)


def test_bad_env_arguments_and_a_rejected_reset_leave_the_stream():
    with pytest.raises(ValueError, match="n_obstacles"):
        gym.make(LEVEL3, n_obstacles=0)
    with pytest.raises(ValueError, match="obstacle_speed_range"):
        gym.make(LEVEL3, obstacle_speed_range=(0.03, 0.01))
    env, fresh = gym.make(LEVEL3), gym.make(LEVEL3)
    env.reset(seed=8)
    fresh.reset(seed=8)
    with pytest.raises(ValueError, match="velocities"):
        env.reset(options={"velocities": np.zeros((2, 2))})
    env.reset()
    fresh.reset()
    np.testing.assert_array_equal(env.unwrapped.task.centers, fresh.unwrapped.task.centers)
    env.close()
    fresh.close()


def test_drift_is_a_registered_compiled_scenario_checked_at_construction():
    from redundant_avoid_env.scenarios import get_scenario

    scenario = get_scenario("drift")
    assert scenario.compiled and scenario.moving and scenario.info()["name"] == "drift"
    with pytest.raises(ValueError, match="workspace_half_width"):
        gym.make(LEVEL3, workspace_half_width=12.0)  # moving centres could start outside the bounce box
    gym.make(LEVEL3, workspace_half_width=14.5).close()  # reach 12 + offset 1.0 + radius 1.0 fits
    env = gym.make("RedundantAvoid-v0", n_obstacles=3, obstacle_speed_range=(0.01, 0.03), workspace_half_width=12.0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="options\\['scenario'\\]='drift'.*workspace_half_width"):
        env.reset(options={"scenario": "drift"})
    env.close()
