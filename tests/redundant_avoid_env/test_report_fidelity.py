"""The readings of the report's notebook as options: the compiled controller's waypoint rules against the numpy
oracle, and the Table-1 sampler's options (the defaults unchanged)."""

from __future__ import annotations

import numpy as np
import pytest
from oracle import controller as oracle_controller

from redundant_avoid_env.arm import PlanarArm, joint_positions_batch
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController
from redundant_avoid_env.scenarios import sample_report_instances

ARM = PlanarArm()


@pytest.mark.parametrize("waypoints", ["exact", "intermediate", "intermediate_unrounded"])
@pytest.mark.parametrize("config", [ControllerConfig(), ControllerConfig.report(1.5, 1.2, 1.0)])
def test_waypoint_rules_match_the_oracle(waypoints: str, config: ControllerConfig) -> None:
    rng = np.random.default_rng(3)
    n = 400
    positions = joint_positions_batch(rng.uniform(-np.pi, np.pi, (n, 6)), ARM.link_lengths)
    # Goals at every distance, near ones included (where the readings differ most).
    goal = positions[:, -1] + rng.normal(size=(n, 2)) * rng.choice([0.05, 0.4, 1.0, 5.0], size=(n, 1))
    centers = rng.uniform(-10, 10, (n, 1, 2))
    radii = np.full((n, 1), 1.0)
    args = (positions, goal, centers, radii, np.zeros_like(centers), np.ones((n, 1), bool))
    cfg = config.with_(ee_waypoints=waypoints)
    fast = NullSpaceController(ARM, cfg).from_positions(*args)
    ref = oracle_controller.NullSpaceController(ARM, cfg).from_positions(*args)
    if config.damping == 0.0:  # the undamped pseudo-inverse is chaotic near singularities: compare where it is not
        keep = np.linalg.norm(ref[0], axis=1) < 10
        assert keep.mean() > 0.9
        np.testing.assert_allclose(fast.joint_velocity[keep], ref[0][keep], atol=1e-7)
    else:
        np.testing.assert_allclose(fast.joint_velocity, ref[0], atol=1e-9)


def test_intermediate_waypoints_shorten_the_step_near_the_goal() -> None:
    q = np.array([[0.5, 0.3, -0.4, 0.2, 0.6, -0.3]])  # a bent arm: the end-effector can move either way
    positions = joint_positions_batch(q, ARM.link_lengths)
    ee = positions[0, -1]
    args = lambda d: (positions, (ee + [0.0, d])[None], np.full((1, 1, 2), 50.0), np.ones((1, 1)),  # noqa: E731
                      np.zeros((1, 1, 2)), np.ones((1, 1), bool))
    exact = NullSpaceController(ARM, ControllerConfig(max_joint_speed=np.inf, damping=1e-3))
    floor = NullSpaceController(ARM, ControllerConfig(max_joint_speed=np.inf, damping=1e-3,
                                                      ee_waypoints="intermediate"))
    # d = 0.9: exact steps 0.5; one intermediate pose (floor(0.9 / 0.5) = 1) halves the distance: 0.45.
    jac = ARM.jacobian(q[0])
    step = lambda c, d: jac @ c.from_positions(*args(d)).joint_velocity[0]  # noqa: E731
    np.testing.assert_allclose(np.linalg.norm(step(exact, 0.9)), 0.5, rtol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(step(floor, 0.9)), 0.45, rtol=1e-3)
    with pytest.raises(ValueError, match="ee_waypoints"):
        ControllerConfig(ee_waypoints="nearest")


def test_report_sampler_options() -> None:
    default = sample_report_instances(np.random.default_rng(0), 300)
    again = sample_report_instances(np.random.default_rng(0), 300, angle_entries=6, inclusive_randint=False)
    np.testing.assert_array_equal(default.q0, again.q0)
    np.testing.assert_array_equal(default.goal, again.goal)
    seven = sample_report_instances(np.random.default_rng(0), 300, angle_entries=7)
    draws = np.deg2rad(np.random.default_rng(0).integers(-180, 180, size=(300, 7)).astype(np.float64))
    np.testing.assert_array_equal(seven.q0, draws[:, :6])
    inclusive = sample_report_instances(np.random.default_rng(1), 5000, inclusive_randint=True)
    assert inclusive.goal.max() == 10.0 and default.goal.max() < 10.0
    with pytest.raises(ValueError, match="angle_entries"):
        sample_report_instances(np.random.default_rng(0), 3, angle_entries=5)
