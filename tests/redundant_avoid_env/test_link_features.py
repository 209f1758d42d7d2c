"""Tests of the ``link_features`` observation (:func:`redundant_avoid_env.task.link_geometry_features`) and of the
``proximity_penalty`` reward term: finite differences, the look-ahead against the env's own next step, the
degenerate cases (no obstacle, obstacle centre on a link, far obstacles), bounds, and input validation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from oracle.task import link_geometry_features as oracle_link_geometry_features
from oracle.task import proximity_cost

import redundant_avoid_env  # noqa: F401  (registers RedundantAvoid-v0)
from agents.policies.baseline import NullSpacePolicy
from redundant_avoid_env.arm import clearances_batch, joint_positions_batch
from redundant_avoid_env.scenarios import Instance
from redundant_avoid_env.task import CLEARANCE_CLIP, PROXIMITY_MARGIN, link_geometry_features, observation_size

N = 6
LINKS = np.full(N, 2.0)
SPEED = 0.2


def random_scene(rng: np.random.Generator, batch: int, k: int):
    q = rng.uniform(-np.pi, np.pi, (batch, N))
    centers = rng.uniform(-8.0, 8.0, (batch, k, 2))
    velocities = rng.uniform(-0.3, 0.3, (batch, k, 2))
    radii = rng.uniform(0.3, 1.0, (batch, k))
    active = rng.random((batch, k)) < 0.7
    active[:, 0] = True  # inactive slots are covered, but every scene has an obstacle (no inf - inf below)
    command = rng.uniform(-1.0, 1.0, (batch, N))
    return q, centers, velocities, np.where(active, radii, 0.0), active, command


def nearest_clearance(positions, centers, radii, active, nearest=None):
    clearance = np.where(active[:, None, :], clearances_batch(positions, centers, radii), np.inf)
    if nearest is None:
        nearest = np.argmin(clearance, axis=2)
    return np.take_along_axis(clearance, nearest[..., None], axis=2)[..., 0], nearest


def featured_scene(seed: int, k: int):
    """A random batch of scenes, its link features, and each link's present clearance to its nearest obstacle."""
    q, centers, velocities, radii, active, command = random_scene(np.random.default_rng(seed), 300, k)
    positions = joint_positions_batch(q, LINKS)
    features = link_geometry_features(positions, centers, velocities, radii, active, LINKS, q, command, SPEED)
    base, nearest = nearest_clearance(positions, centers, radii, active)
    near = base < CLEARANCE_CLIP
    assert near.any() and (~near).any()
    return q, centers, velocities, radii, active, command, positions, features, base, nearest, near


def test_gradient_matches_finite_differences() -> None:
    q, centers, _, radii, active, _, _, features, base, nearest, near = featured_scene(0, 3)
    eps = 1e-6
    for j in range(N):
        step = np.zeros(N)
        step[j] = SPEED * eps
        moved, _ = nearest_clearance(joint_positions_batch(q + step, LINKS), centers, radii, active, nearest)
        numeric = (moved - base) / eps
        np.testing.assert_allclose(features[..., j][near], numeric[near], atol=1e-4)
    # Joints beyond a link do not move it.
    later = np.triu(np.ones((N, N), dtype=bool), k=1)
    assert np.all(features[:, :, :N][:, later] == 0.0)


def test_look_ahead_and_obstacle_drift() -> None:
    q, centers, velocities, radii, active, command, positions, features, base, nearest, near = featured_scene(1, 2)
    ahead, _ = nearest_clearance(joint_positions_batch(q + SPEED * command, LINKS), centers + velocities, radii,
                                 active, nearest)
    np.testing.assert_allclose(features[..., N + 1][near], np.minimum(ahead, CLEARANCE_CLIP)[near], atol=1e-12)
    # Drift: the clearance's rate of change for a still arm, as the obstacle moves.
    step = 1e-6
    drifted, _ = nearest_clearance(positions, centers + step * velocities, radii, active, nearest)
    np.testing.assert_allclose(features[..., N][near], ((drifted - base) / step)[near], atol=1e-4)
    # Far links carry no information: zeros and the clip value.
    assert np.all(features[~near][:, : N + 1] == 0.0) and np.all(features[~near][:, N + 1] == CLEARANCE_CLIP)


def test_compiled_features_match_the_numpy_oracle() -> None:
    for seed, k in ((4, 1), (5, 3)):
        q, centers, velocities, radii, active, command = random_scene(np.random.default_rng(seed), 200, k)
        positions = joint_positions_batch(q, LINKS)
        args = (positions, centers, velocities, radii, active, LINKS, q, command, SPEED)
        np.testing.assert_allclose(link_geometry_features(*args), oracle_link_geometry_features(*args), atol=1e-12,
                                   rtol=0)


def test_degenerate_scenes_give_finite_features() -> None:
    q = np.zeros((3, N))  # the straight arm along +y
    positions = joint_positions_batch(q, LINKS)
    # Obstacle centre exactly on link 2; an inactive slot; and a scene with no obstacle slots at all.
    centers = np.array([[[0.0, 5.0], [1.0, 1.0]]] * 3)
    active = np.array([[True, False]] * 3)
    radii = np.where(active, 0.5, 0.0)
    features = link_geometry_features(positions, centers, np.zeros_like(centers), radii, active, LINKS, q,
                                      np.zeros((3, N)), SPEED)
    assert np.all(np.isfinite(features))
    # On the link, the normal falls back to the link's left normal (-x): turning joint 0 (counter-clockwise)
    # moves link 2's point at y=5 towards -x, i.e. along that normal, so the clearance grows.
    assert features[0, 2, 0] == pytest.approx(5.0 * SPEED)
    empty = link_geometry_features(positions, np.zeros((3, 0, 2)), np.zeros((3, 0, 2)), np.zeros((3, 0)),
                                   np.zeros((3, 0), dtype=bool), LINKS, q, np.zeros((3, N)), SPEED)
    assert np.all(empty[..., : N + 1] == 0.0) and np.all(empty[..., N + 1] == CLEARANCE_CLIP)


def test_env_look_ahead_predicts_the_next_clearances_under_zero_residual() -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="residual", link_features=True)
    base = observation_size(N, 1, "residual")
    assert env.observation_space.shape == (base + N * (N + 2),)
    obs, _ = env.reset(seed=5, options={"scenario": "moving_crossing"})
    checked = 0
    for _ in range(40):
        predicted = obs[base:].reshape(N, N + 2)[:, -1]
        obs, _, terminated, truncated, _ = env.step(np.zeros(N, np.float32))
        clearances = obs[2 * N + 12: 3 * N + 12]  # the observation's own per-link clearances (one obstacle)
        near = predicted < CLEARANCE_CLIP
        np.testing.assert_allclose(predicted[near], clearances[near], atol=1e-5)  # float32
        checked += int(near.sum())
        if terminated or truncated:
            break
    assert checked > 20


def test_env_with_link_features_passes_the_checker_and_stays_in_bounds() -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="residual", link_features=True, n_obstacles=2,
                   obstacle_speed_range=(0.3, 0.6))
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(300):
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, N).astype(np.float32))
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            obs, _ = env.reset()
    policy = NullSpacePolicy(env)
    assert policy.obs_dim == env.observation_space.shape[0]
    assert np.all(policy.predict(obs)[0] == 0.0)


@pytest.mark.parametrize("margin", [None, 0.8])
def test_proximity_penalty_is_the_documented_sum_over_links(margin: float | None) -> None:
    kwargs = {} if margin is None else {"proximity_margin": margin}
    env = gym.make("RedundantAvoid-v0", action_mode="joint_velocity", proximity_penalty=2.5, **kwargs)
    env.reset(seed=0, options={"q0": np.zeros(N), "goal": [-6.0, -6.0], "centers": [[0.8, 6.0]], "radii": [0.5]})
    used = PROXIMITY_MARGIN if margin is None else margin
    seen, early = 0.0, 0
    for _ in range(40):
        *_, info = env.step(np.array([-0.3, 0, 0, 0, 0, 0], np.float32))  # sweeps the straight arm into it
        clearances = env.unwrapped.task.link_clearances[0]
        expected = -2.5 * np.sum(np.maximum(0.0, 1.0 - clearances / used))
        assert info["reward_proximity"] == pytest.approx(expected, abs=1e-12)
        seen = min(seen, info["reward_proximity"])
        # a step that only the wider margin charges: no link within 0.2, some within 0.8
        early += int(info["reward_proximity"] < 0.0 and clearances.min() > PROXIMITY_MARGIN)
    assert seen < -2.5  # in collision: more than one link's worth
    assert (early > 0) == (margin is not None)
    assert proximity_cost(np.array([[PROXIMITY_MARGIN, 10.0, 0.0]]))[0] == pytest.approx(1.0)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"proximity_penalty": -1.0}, "proximity_penalty must be a finite number >= 0"),
    ({"proximity_penalty": float("nan")}, "proximity_penalty must be a finite number >= 0"),
    ({"proximity_margin": 0.0}, "proximity_margin"),
    ({"proximity_margin": float("inf")}, "proximity_margin"),
    ({"collision_penalty": "a lot"}, "collision_penalty must be a finite number >= 0"),
    ({"link_features": "yes"}, "link_features must be a bool"),
])
def test_bad_arguments_are_named(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        gym.make("RedundantAvoid-v0", **kwargs)
    with pytest.raises(ValueError, match=message):
        gym.make_vec("RedundantAvoid-v0", num_envs=2, vectorization_mode="vector_entry_point", **kwargs)


# ----------------------------------------------------------------------------------------------------------
# residual_gate="look_ahead"
# ----------------------------------------------------------------------------------------------------------


def test_look_ahead_clearance_is_the_next_step_under_the_controller() -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="residual", residual_gate="look_ahead")
    env.reset(seed=2, options={"scenario": "moving_crossing"})
    task = env.unwrapped.task
    for _ in range(30):
        predicted = task.look_ahead_clearance()[0]
        *_, info = env.step(np.zeros(N, np.float32))
        assert info["min_clearance"] == pytest.approx(predicted, abs=1e-12)


def test_look_ahead_gate_is_closed_away_from_obstacles_and_open_near_them() -> None:
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (60, N)).astype(np.float32)
    opened = closed = 0
    for seed, scenario in enumerate(("random", "random", "arm_blocked", "on_path", "moving_crossing", "failure")):
        gated = gym.make("RedundantAvoid-v0", action_mode="residual", residual_gate="look_ahead")
        plain = gym.make("RedundantAvoid-v0", action_mode="residual")
        gated.reset(seed=seed, options={"scenario": scenario})
        plain.reset(seed=seed, options={"scenario": scenario})
        for action in actions:
            task = gated.unwrapped.task
            weight = task.residual_gate_weight()[0]
            look_ahead = task.look_ahead_clearance()[0]
            # Same state in both envs: pin the plain one's state to the gated one's and step both.
            k = int(task.active[0].sum())
            plain.unwrapped.task.load(slice(None), [Instance(task.q[0].copy(), task.goal[0].copy(),
                                                             task.centers[0, :k].copy(), task.velocities[0, :k].copy(),
                                                             task.radii[0, :k].copy())])
            _, _, term, trunc, info = gated.step(action)
            _, _, _, _, expected = plain.step(weight * action)
            np.testing.assert_allclose(gated.unwrapped.task.q, plain.unwrapped.task.q, atol=1e-12)
            if look_ahead >= 0.6:
                assert weight == 0.0
                closed += 1
            elif look_ahead <= 0.2:
                assert weight == 1.0
                opened += 1
            if term or trunc:
                break
    assert closed > 50 and opened > 0


#: Controller settings that change only the analytic controller's command (not the end-effector resolution,
#: which shares the controller's ``damping``).
OTHER_CONTROLLER = {"avoid_gain": 2.0, "safety_distance": 1.0, "influence_distance": 3.0, "ee_speed": 0.2,
                    "alpha": 0.3}


def towards_goal(env: gym.Env, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A seeded noisy action: end_effector mode heads for the goal (so the arm meets the crossing obstacle)."""
    noise = rng.uniform(-0.3, 0.3, env.action_space.shape)
    if env.action_space.shape != (2,):
        return noise.astype(np.float32)
    offset = env.unwrapped.observation_layout.block(obs, "goal_offset")
    return np.clip(offset / max(np.linalg.norm(offset), 1e-9) + noise, -1, 1).astype(np.float32)


def featured_rollout(action_mode: str, controller: dict | None, steps: int = 60) -> np.ndarray:
    """The observations of one seeded ``moving_crossing`` episode under :func:`towards_goal`'s actions."""
    env = gym.make("RedundantAvoid-v0", action_mode=action_mode, link_features=True, obstacle_side_features=True,
                   controller=controller)
    obs, _ = env.reset(seed=3, options={"scenario": "moving_crossing"})
    rng = np.random.default_rng(3)
    seen = [obs]
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(towards_goal(env, obs, rng))
        seen.append(obs)
        if terminated or truncated:
            break
    return np.array(seen)


def test_end_effector_observation_does_not_depend_on_the_controller() -> None:
    # Nothing of the controller may enter the end_effector mode's observation (link features included); residual
    # mode observes the controller's command, so the same change of settings must show there.
    default, other = featured_rollout("end_effector", None), featured_rollout("end_effector", OTHER_CONTROLLER)
    assert default.shape == other.shape and len(default) > 20
    look_ahead = default[:, observation_size(N, 1, "end_effector") + N + 1::N + 2][:, :N]
    assert np.sum(look_ahead < CLEARANCE_CLIP) > 10  # the arm came near the obstacle: the look-ahead was at work
    np.testing.assert_array_equal(default, other)
    residual, residual_other = featured_rollout("residual", None), featured_rollout("residual", OTHER_CONTROLLER)
    assert residual.shape != residual_other.shape or not np.array_equal(residual, residual_other)


def test_end_effector_look_ahead_is_under_the_last_applied_command() -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="end_effector", link_features=True)
    task = env.unwrapped.task
    base = observation_size(N, 1, "end_effector")
    obs, _ = env.reset(seed=5, options={"scenario": "moving_crossing"})
    rng = np.random.default_rng(5)
    checked = differ = 0
    for step in range(40):
        command = np.zeros((1, N)) if step == 0 else task.previous_command
        assert step == 0 or np.any(command != 0.0)
        expected = link_geometry_features(task.positions, task.centers, task.velocities,
                                          np.where(task.active, task.radii, 0.0), task.active, LINKS, task.q,
                                          command, SPEED)[0]
        under_controller = link_geometry_features(task.positions, task.centers, task.velocities,
                                                  np.where(task.active, task.radii, 0.0), task.active, LINKS, task.q,
                                                  task.controller_command(), SPEED)[0]
        features = obs[base:].reshape(N, N + 2)
        np.testing.assert_allclose(features, expected.astype(np.float32), atol=1e-5)
        near = expected[:, -1] < CLEARANCE_CLIP
        checked += int(near.sum())
        # the controller's look-ahead is another number: this test tells the two apart
        differ += int(np.sum(np.abs(under_controller[near, -1] - expected[near, -1]) > 1e-3))
        obs, _, terminated, truncated, _ = env.step(towards_goal(env, obs, rng))
        if terminated or truncated:
            break
    assert checked > 10 and differ > 5
