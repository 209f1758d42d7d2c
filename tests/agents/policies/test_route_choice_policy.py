"""The route-choice composition: its options' geometry, the controller executing a chosen option, the wrapper."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policies.baseline import NullSpacePolicy
from agents.policies.env_wrappers import ENV_WRAPPERS, network_shape
from agents.policies.route_choice import (
    RouteChoicePolicy,
    ViaPoints,
    blocking_obstacle,
    goal_frame_features,
    passed,
    route_targets,
)
from agents.training.route_choice import level_config
from redundant_avoid_env.controller import NullSpaceController
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

LEVEL1 = "RedundantAvoidLevel1-v0"


@pytest.mark.parametrize("values, message", [
    ({"margins": []}, "margins"), ({"margins": [1.0, -0.5]}, "margins"), ({"margins": [np.nan]}, "margins"),
    ({"switch_radius": 0.0}, "switch_radius"), ({"switch_radius": np.inf}, "switch_radius"),
    ({"width": 2.0}, "unknown route_choice settings"),
])
def test_bad_settings_are_refused(values: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ViaPoints.from_dict(values)


def test_settings_round_trip() -> None:
    settings = ViaPoints((0.5, 2.0), 0.8)
    assert ViaPoints.from_dict(settings.to_dict()) == settings and settings.n_options == 5


def test_via_points_flank_the_blocking_obstacle() -> None:
    ee, goal = np.array([[0.0, 0.0]]), np.array([[10.0, 0.0]])
    # Obstacle 1 sits on the segment; obstacle 0 is off it; slot 2 is empty (inactive) though nearer.
    centers = np.array([[[3.0, 4.0], [5.0, 0.2], [1.0, 0.0]]])
    radii = np.array([[0.5, 1.0, 0.5]])
    active = np.array([[True, True, False]])
    k, present = blocking_obstacle(ee, goal, centers, radii, active)
    assert k.tolist() == [1] and present.tolist() == [True]
    settings = ViaPoints((0.5, 2.0))
    vias = settings.vias(ee, goal, centers, radii, active)[0]
    np.testing.assert_allclose(vias[0], goal[0])
    u = goal[0] - centers[0, 1]
    u /= np.linalg.norm(u)
    left = np.array([-u[1], u[0]])
    for j, margin in enumerate((0.5, 2.0)):
        np.testing.assert_allclose(vias[1 + j], centers[0, 1] + (1.0 + margin) * left)
        np.testing.assert_allclose(vias[3 + j], centers[0, 1] - (1.0 + margin) * left)
    assert vias[1, 1] > 0 > vias[3, 1]  # left of the obstacle-goal direction first


def test_no_active_obstacle_every_option_is_the_goal() -> None:
    vias = ViaPoints().vias(np.zeros((2, 2)), np.ones((2, 2)), np.zeros((2, 1, 2)), np.ones((2, 1)),
                            np.zeros((2, 1), dtype=bool))
    np.testing.assert_allclose(vias, np.ones_like(vias))


def test_route_targets_switch_to_the_goal_once_the_via_point_is_passed() -> None:
    vias = np.array([[[9.0, 0.0], [2.0, 2.0]]] * 3)
    # near the via-point; far from it and farther from the goal than it; far from it but nearer the goal
    ee = np.array([[2.1, 2.0], [0.0, 0.0], [7.0, 1.0]])
    goal = np.array([[9.0, 0.0]] * 3)
    target = route_targets(vias, np.array([1, 1, 1]), ee, goal, 0.6)
    np.testing.assert_allclose(target, [[9.0, 0.0], [2.0, 2.0], [9.0, 0.0]])
    assert passed(vias[:, 1], ee, goal, 0.6).tolist() == [True, False, True]
    np.testing.assert_allclose(route_targets(vias, np.zeros(3, int), ee, goal, 0.6), goal)


def _level1_obs(n: int, seed: int) -> tuple[RedundantAvoidVectorEnv, np.ndarray]:
    venv = RedundantAvoidVectorEnv(num_envs=n, config=level_config(LEVEL1))
    obs, _ = venv.reset(seed=seed)
    return venv, obs


def test_option_zero_is_the_controller_and_a_side_option_aims_at_its_via_point() -> None:
    venv, obs = _level1_obs(6, 5)
    settings = ViaPoints()
    baseline = NullSpacePolicy(venv.config)
    policy = RouteChoicePolicy(venv.config, lambda o: np.eye(settings.n_options)[np.zeros(len(o), int)], settings)
    np.testing.assert_allclose(policy(obs), baseline(obs), atol=1e-6)
    assert policy.last_choice.tolist() == [0] * 6
    side = RouteChoicePolicy(venv.config, lambda o: np.eye(settings.n_options)[np.full(len(o), 3)], settings)
    layout = venv.config.observation_layout
    q, goal, ee = layout.joint_angles(obs), layout.goal(obs), layout.end_effector(obs)
    slots = layout.obstacles(obs)
    vias = settings.vias(ee, goal, slots.centers, slots.radii, slots.active)[:, 3]
    expected = NullSpaceController(venv.config.arm, venv.config.controller_config)(
        q, vias, slots.centers, slots.radii, slots.velocities, slots.active).joint_velocity
    np.testing.assert_allclose(side(obs), np.clip(expected / venv.config.max_joint_speed, -1, 1), atol=1e-6)
    assert not np.allclose(side(obs), baseline(obs))


def test_policy_refuses_bad_input() -> None:
    venv, obs = _level1_obs(2, 0)
    with pytest.raises(ValueError, match="joint_velocity"):
        RouteChoicePolicy(level_config(LEVEL1, action_mode="end_effector"), lambda o: o)
    policy = RouteChoicePolicy(venv.config, lambda o: np.zeros((len(o), 3)))
    with pytest.raises(ValueError, match="scores"):
        policy(obs)
    bad = obs.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        RouteChoicePolicy(venv.config, lambda o: np.zeros((len(o), 11)))(bad)


def test_wrapper_declares_its_network_outputs() -> None:
    config = level_config(LEVEL1)
    spec = {"route_choice": {"margins": [1.0, 2.0, 3.0], "switch_radius": 0.6}}
    features, _ = goal_frame_features(config.observation_layout, np.asarray(config.link_lengths),
                                      np.zeros((1, config.observation_layout.size), np.float32))
    assert network_shape(spec, config, (34, 6)) == (features.shape[1], 7)
    assert network_shape({"route_choice": {**spec["route_choice"], "inputs": "observation"}}, config, (34, 6)) == (
        config.observation_layout.size, 7)
    assert network_shape(None, config, (34, 6)) == (34, 6)
    wrapper = ENV_WRAPPERS["route_choice"]
    assert wrapper.action_modes == ("joint_velocity",) and wrapper.env_kwargs["obstacle_side_features"] is True
    with pytest.raises(ValueError, match="not through a VecEnv"):
        wrapper.vec_env(None, ViaPoints())


def test_goal_frame_features_turn_with_the_scene_and_mirror_by_their_signs() -> None:
    from redundant_avoid_env.env import RedundantAvoidEnv

    config = level_config(LEVEL1)
    q0 = np.array([0.3, -0.5, 0.4, 0.2, -0.3, 0.6])
    scene = {"goal": np.array([0.0, 8.0]), "centers": np.array([[1.5, 4.0]]), "velocities": np.zeros((1, 2)),
             "radii": np.array([0.8])}

    def features(q: np.ndarray, goal: np.ndarray, centers: np.ndarray) -> np.ndarray:
        env = RedundantAvoidEnv(config=config)
        obs, _ = env.reset(seed=0, options={**scene, "q0": q, "goal": goal, "centers": centers})
        return goal_frame_features(config.observation_layout, np.asarray(config.link_lengths), obs[None])

    base, sign = features(q0, scene["goal"], scene["centers"])
    # The goal on +y: mirroring the scene across the y axis negates every joint angle and every x.
    mirrored, _ = features(-q0, scene["goal"], scene["centers"] * [-1.0, 1.0])
    np.testing.assert_allclose(mirrored, base * sign, atol=1e-4)
    # Turning the whole scene about the base leaves the features as they were.
    turn = 0.7
    rotation = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    q_turned = q0 + np.array([turn, 0, 0, 0, 0, 0])
    turned, _ = features(q_turned, rotation @ scene["goal"], scene["centers"] @ rotation.T)
    np.testing.assert_allclose(turned, base, atol=1e-4)
    assert not np.allclose(mirrored, base, atol=1e-2)


def test_mirror_values_swap_the_sides() -> None:
    settings = ViaPoints((1.0, 2.0))
    values = np.array([[0.1, 0.2, 0.3, 0.4, 0.5]])
    np.testing.assert_allclose(settings.mirror_values(values), [[0.1, 0.4, 0.5, 0.2, 0.3]])


@pytest.mark.parametrize("angles", [(90.0,), (30.0, 90.0, 150.0)])
def test_mirror_values_match_the_mirrored_scenes_options(angles: tuple[float, ...]) -> None:
    """Option ``k`` of a scene mirrored across the base–goal line is the mirror image of option
    ``mirror_values``'s ``k`` in the scene itself (same angle and margin, the other side)."""
    settings = ViaPoints((0.5, 2.0), angles=angles)
    rng = np.random.default_rng(3)
    ee, goal = rng.normal(size=(20, 2)) * [2.0, 1.0] + [0.0, 2.0], np.tile([0.0, 9.0], (20, 1))
    centers, radii = rng.normal(size=(20, 1, 2)) + [0.0, 5.0], np.full((20, 1), 0.8)
    active = np.ones((20, 1), dtype=bool)
    flip = np.array([-1.0, 1.0])  # the goal on +y: the base–goal line is the y axis
    vias = settings.vias(ee, goal, centers, radii, active)
    mirrored = settings.vias(ee * flip, goal * flip, centers * flip, radii, active)
    order = settings.mirror_values(np.arange(settings.n_options, dtype=float)[None])[0].astype(int)
    np.testing.assert_allclose(mirrored, vias[:, order] * flip, atol=1e-12)
    assert not np.allclose(mirrored, vias * flip, atol=1e-3)  # the sides do swap
