"""Tests of the ``obstacle_side_features`` observation option (which way round each obstacle,
:func:`redundant_avoid_env.kernels.obstacle_sides_row`): off by default, shape and bounds, its meaning on a
hand-made configuration and against a numpy twin, single env = vector env, and the other blocks unchanged."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import redundant_avoid_env  # noqa: F401  (registers the levels)
from redundant_avoid_env.observation import SIDE_FIELDS, ObservationLayout
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

LEVEL2 = dict(redundant_avoid_env.LEVELS["RedundantAvoidLevel2-v0"].kwargs)


def numpy_sides(positions: np.ndarray, goal: np.ndarray, centers: np.ndarray, active: np.ndarray,
                reach: float) -> np.ndarray:
    """An independent twin of the block: ``(1 + 3 K,)`` for one state (positions ``(n + 1, 2)``)."""
    base, ee = positions[0], positions[-1]

    def bearing(point: np.ndarray) -> float:
        angle = np.arctan2(*(point - base)[::-1]) - np.arctan2(*(ee - base)[::-1])
        return float(np.mod(angle + np.pi, 2 * np.pi) - np.pi) / np.pi

    out = [bearing(goal)]
    u = (goal - base) / np.linalg.norm(goal - base)
    for c, on in zip(centers, active, strict=True):
        if not on:
            out += [0.0, 0.0, 0.0]
            continue
        a, b = positions[:-1], positions[1:]
        d = b - a
        s = np.clip(np.einsum("ij,ij->i", c - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
        w = c - (a + s[:, None] * d)
        nearest = int(np.argmin(np.linalg.norm(w, axis=1)))
        du = d[nearest] / np.linalg.norm(d[nearest])
        rel = c - base
        out += [bearing(c), float(u[0] * rel[1] - u[1] * rel[0]) / reach,
                float(du[0] * w[nearest, 1] - du[1] * w[nearest, 0]) / reach]
    return np.clip(np.array(out), -2.0, 2.0)


def test_off_by_default_and_the_level0_observation_is_unchanged() -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="residual")
    assert not env.unwrapped.config.obstacle_side_features
    assert "obstacle_sides" not in env.unwrapped.observation_layout.slices
    assert env.observation_space.shape == (ObservationLayout(6, 1, residual=True).size,) == (6 * 4 + 6 + 6,)
    on = gym.make("RedundantAvoid-v0", action_mode="residual", obstacle_side_features=True)
    a, _ = env.reset(seed=4)
    b, _ = on.reset(seed=4)
    np.testing.assert_array_equal(a, b[: a.size])  # the new block is appended, the others are as they were


@pytest.mark.parametrize("kwargs", [{"action_mode": "residual", "link_features": True, **LEVEL2},
                                    {"action_mode": "joint_velocity", "scenario": "trap"}])
def test_shape_bounds_and_checker(kwargs: dict) -> None:
    env = gym.make("RedundantAvoid-v0", obstacle_side_features=True, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    layout = env.unwrapped.observation_layout
    k = env.unwrapped.config.n_obstacles
    where = layout.slices["obstacle_sides"]
    assert where.stop == layout.size and where.stop - where.start == 1 + len(SIDE_FIELDS) * k
    low, high = env.observation_space.low[where], env.observation_space.high[where]
    np.testing.assert_array_equal(high, -low)
    assert high[0] == 1.0 and np.all(high[1::3] == 1.0) and np.all(high[2::3] == 2.0) and np.all(high[3::3] == 2.0)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=1)
    for _ in range(60):
        assert env.observation_space.contains(obs)
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        if terminated or truncated:
            obs, _ = env.reset()


def test_hand_made_configuration_gives_the_expected_signs() -> None:
    # q = 0: the arm points straight up (+y), end-effector at (0, 12). The goal (-8, 4) lies counter-clockwise
    # of it about the base; the obstacle at (3, 6) is clockwise of the end-effector, right of the base-goal line
    # and right of the arm (a link pointing up has -x on its left).
    env = gym.make("RedundantAvoid-v0", action_mode="residual", obstacle_side_features=True)
    options = {"q0": np.zeros(6), "goal": np.array([-8.0, 4.0]), "centers": np.array([[3.0, 6.0]]),
               "velocities": np.zeros((1, 2)), "radii": np.array([0.5])}
    obs, _ = env.reset(seed=0, options=options)
    goal_bearing, slots = env.unwrapped.observation_layout.obstacle_sides(obs)
    expected_goal = (np.arctan2(4.0, -8.0) - np.pi / 2) / np.pi
    assert goal_bearing == pytest.approx(expected_goal, abs=1e-6) and goal_bearing > 0
    bearing, line, arm = slots[0]
    assert bearing == pytest.approx((np.arctan2(6.0, 3.0) - np.pi / 2) / np.pi, abs=1e-6) and bearing < 0
    u = np.array([-8.0, 4.0]) / np.hypot(8.0, 4.0)
    assert line == pytest.approx((u[0] * 6.0 - u[1] * 3.0) / 12.0, abs=1e-6) and line < 0
    assert arm == pytest.approx(-3.0 / 12.0, abs=1e-6)
    # The mirror image flips every sign.
    mirrored = {**options, "goal": np.array([8.0, 4.0]), "centers": np.array([[-3.0, 6.0]])}
    obs, _ = env.reset(seed=0, options=mirrored)
    goal_m, slots_m = env.unwrapped.observation_layout.obstacle_sides(obs)
    np.testing.assert_allclose([goal_m, *slots_m[0]], [-goal_bearing, *(-slots[0])], atol=1e-6)


def test_matches_the_numpy_twin_on_random_states() -> None:
    venv = RedundantAvoidVectorEnv(num_envs=8, action_mode="residual", obstacle_side_features=True, **LEVEL2)
    layout = venv.observation_layout
    obs, _ = venv.reset(seed=3)
    rng = np.random.default_rng(3)
    for step in range(30):
        task = venv.task
        goal_bearing, slots = layout.obstacle_sides(obs)
        for i in range(8):
            want = numpy_sides(task.positions[i], task.goal[i], task.centers[i], task.active[i], 12.0)
            got = np.concatenate(([goal_bearing[i]], slots[i].ravel()))
            np.testing.assert_allclose(got, want, atol=2e-6, err_msg=f"step {step} row {i}")
        obs, *_ = venv.step(rng.uniform(-0.5, 0.5, (8, 6)).astype(np.float32))


def test_single_env_equals_vector_env() -> None:
    kwargs = {"action_mode": "residual", "obstacle_side_features": True, "link_features": True, **LEVEL2}
    venv = RedundantAvoidVectorEnv(num_envs=3, **kwargs)
    singles = [gym.make("RedundantAvoid-v0", **kwargs) for _ in range(3)]
    obs, _ = venv.reset(seed=11)
    single_obs = [env.reset(seed=11 + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(single_obs))
    rng = np.random.default_rng(2)
    for _ in range(25):
        actions = rng.uniform(-0.5, 0.5, (3, 6)).astype(np.float32)
        obs, *_ = venv.step(actions)
        stepped = [env.step(actions[i]) for i, env in enumerate(singles)]
        alive = [i for i, s in enumerate(stepped) if not (s[2] or s[3])]
        np.testing.assert_array_equal(obs[alive], np.stack([stepped[i][0] for i in alive]))
        if len(alive) < 3:
            break


def test_bad_value_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="obstacle_side_features must be a bool"):
        gym.make("RedundantAvoid-v0", obstacle_side_features="yes")
