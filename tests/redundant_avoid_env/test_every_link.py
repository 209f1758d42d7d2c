"""The ``checked_points="every_link"`` option: one avoiding task per link and obstacle."""

from __future__ import annotations

import numpy as np

from agents.evaluation.harness import run_episodes
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController, critical_points

ARM = PlanarArm()


def test_every_link_critical_points_are_each_links_closest_point():
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (5, 6))
    positions = ARM.joint_positions_batch(q)
    centers = rng.uniform(-6, 6, (5, 2, 2))
    radii = np.full((5, 2), 0.5)
    crit, link_clearances = critical_points(positions, centers, radii, np.ones((5, 2), dtype=bool), "every_link")
    assert crit.clearance.shape == (5, 12)
    for row in range(5):
        for link in range(6):
            for k in range(2):
                task = link * 2 + k
                assert crit.link[row, task] == link
                exact = ARM.clearances(q[row], centers[row], radii[row])[link, k]
                assert crit.clearance[row, task] == np.float64(link_clearances[row, link, k])
                np.testing.assert_allclose(crit.clearance[row, task], exact, atol=1e-12)
                np.testing.assert_allclose(np.linalg.norm(crit.normal[row, task]), 1.0, atol=1e-12)


def test_every_link_command_is_finite_and_batched_like_single_calls():
    rng = np.random.default_rng(1)
    controller = NullSpaceController(ARM, ControllerConfig(checked_points="every_link"))
    q = rng.uniform(-np.pi, np.pi, (8, 6))
    goal = rng.uniform(-8, 8, (8, 2))
    positions = ARM.joint_positions_batch(q)
    # Obstacles right next to a joint, so that two links are near at once.
    centers = positions[:, 3:4, :] + 0.8
    radii = np.full((8, 1), 0.5)
    out = controller(q, goal, centers, radii)
    assert np.all(np.isfinite(out.joint_velocity))
    for row in range(8):
        single = controller.joint_velocity(q[row], goal[row], centers[row], radii[row])
        np.testing.assert_allclose(out.joint_velocity[row], single, atol=1e-12)


def test_every_link_collides_no_more_than_the_single_critical_point_on_moving_obstacles():
    # The measured claim of the ControllerConfig docstring, on a small seeded episode set.
    def zeros(observation):
        return np.zeros((observation.shape[0], 6), dtype=np.float32)

    counts = {}
    for mode in ("segments", "every_link"):
        kwargs = {"action_mode": "residual", "controller": {"checked_points": mode}}
        counts[mode] = int(run_episodes(zeros, 300, seed=7, env_kwargs=kwargs, n_envs=50).results.collided.sum())
    assert counts["every_link"] <= counts["segments"]
