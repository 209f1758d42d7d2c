"""Tests of the factor-graph planner (``redundant_avoid_env.planning``) and the ``trap`` protocol."""

from __future__ import annotations

import gtsam
import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env  # noqa: F401  (registers the env)
from redundant_avoid_env.arm import PlanarArm, clearances_batch, joint_positions_batch
from redundant_avoid_env.config import scenario_name
from redundant_avoid_env.planning import (
    Plan,
    PlannerConfig,
    _centers_at,
    _Problem,
    goal_error,
    interval_error,
    plan_instance,
    plan_trajectory,
    predict_centers,
)
from redundant_avoid_env.scenarios import (
    NAMED_SCENARIOS,
    StrictSampling,
    TrapSampling,
    _is_feasible_one,
    sample_trap_instance,
)

ARM = PlanarArm()
LENGTHS = ARM.link_lengths


def central_difference(f, x, h=1e-6):
    columns = []
    for j in range(x.size):
        step = np.zeros_like(x)
        step[j] = h
        columns.append((f(x + step) - f(x - step)) / (2 * h))
    return np.stack(columns, axis=1)


# ----------------------------------------------------------------------------------------------------------
# Jacobians against numerical differentiation
# ----------------------------------------------------------------------------------------------------------

def _interval_case():
    rng = np.random.default_rng(3)
    qa = rng.uniform(-1, 1, 6)
    # Some joints beyond the speed limit (0.3), some within, none at the kink.
    qb = qa + np.array([0.5, -0.6, 0.1, -0.05, 0.45, 0.2])
    centers = np.stack([np.array([[1.0, 3.0], [-2.0, 5.0]]) + 0.1 * s for s in range(4)])  # (S=4, K=2, 2)
    radii = np.array([0.7, 0.5])
    return qa, qb, centers, radii


def test_interval_factor_jacobians_match_finite_differences():
    qa, qb, centers, radii = _interval_case()
    eps = 50.0  # every obstacle hinge active: the error is smooth around this point
    err, ha, hb = interval_error(qa, qb, LENGTHS, centers, radii, eps, 0.3)
    assert err.shape == (6 + 4 * 6 * 2,)
    assert np.count_nonzero(err[:6]) == 3  # the three joints beyond the limit
    num_a = central_difference(lambda x: interval_error(x, qb, LENGTHS, centers, radii, eps, 0.3)[0], qa)
    num_b = central_difference(lambda x: interval_error(qa, x, LENGTHS, centers, radii, eps, 0.3)[0], qb)
    np.testing.assert_allclose(ha, num_a, atol=1e-6)
    np.testing.assert_allclose(hb, num_b, atol=1e-6)


def test_interval_factor_inactive_hinge_is_zero_with_zero_jacobian():
    qa, qb, centers, radii = _interval_case()
    err, ha, hb = interval_error(qa, qa + 0.01, LENGTHS, centers + 100.0, radii, 0.3, 0.3)
    assert not err.any() and not ha.any() and not hb.any()


def test_interval_factor_clearance_is_the_exact_segment_distance():
    qa, qb, centers, radii = _interval_case()
    eps = 50.0
    err, _, _ = interval_error(qa, qb, LENGTHS, centers, radii, eps, 10.0)
    for s in range(4):
        q = qa + (s + 1) / 4 * (qb - qa)
        expected = ARM.clearances(q, centers[s], radii)  # the GTSAM Pose2 reference, (links, K)
        got = eps - err[6 + s * 12: 6 + (s + 1) * 12].reshape(6, 2)
        np.testing.assert_allclose(got, expected, atol=1e-9)


def test_goal_factor_jacobian_matches_finite_differences_and_the_gtsam_reference():
    q = np.array([0.3, -0.4, 0.9, 0.1, -1.2, 0.5])
    goal = np.array([2.0, -3.0])
    err, jac = goal_error(q, LENGTHS, goal)
    np.testing.assert_allclose(err, ARM.joint_positions(q)[-1] - goal, atol=1e-12)
    np.testing.assert_allclose(jac, central_difference(lambda x: goal_error(x, LENGTHS, goal)[0], q), atol=1e-6)
    np.testing.assert_allclose(jac, ARM.jacobian(q), atol=1e-12)


def test_gtsam_custom_factors_linearize_to_the_numerical_jacobian():
    """The callbacks as GTSAM sees them: each factor's whitened linearisation against finite differences of its
    whitened error."""
    inst = NAMED_SCENARIOS["failure"]
    config = PlannerConfig(n_intervals=3, min_intervals=3, safety_margin=3.0)
    track = np.repeat(inst.centers[None], config.n_steps + 1, axis=0)
    problem = _Problem(inst.q0, inst.goal, track, inst.radii, LENGTHS, config)
    rng = np.random.default_rng(0)
    states = inst.q0 + np.cumsum(rng.uniform(-0.3, 0.3, (4, 6)), axis=0)
    values = problem.values(states)
    checked = 0
    for index in range(problem.graph.size()):
        factor = problem.graph.at(index)
        if not isinstance(factor, gtsam.CustomFactor):
            continue
        keys = list(factor.keys())
        linear = factor.linearize(values)
        matrix, rhs = linear.jacobian()
        for position, key in enumerate(keys):
            def whitened(x, key=key, factor=factor):
                shifted = gtsam.Values(values)
                shifted.update(key, x)
                return factor.whitenedError(shifted)
            numerical = central_difference(whitened, values.atVector(key))
            np.testing.assert_allclose(matrix[:, 6 * position:6 * (position + 1)], numerical, atol=1e-6 * max(
                1.0, np.abs(numerical).max()))
        np.testing.assert_allclose(rhs, -factor.whitenedError(values), atol=1e-9)
        checked += 1
    assert checked == 4  # three interval factors and the goal factor


# ----------------------------------------------------------------------------------------------------------
# Plans
# ----------------------------------------------------------------------------------------------------------

def _exact_min_clearance(plan: Plan, inst, config: PlannerConfig, per_step: int = 16) -> float:
    """Independent check: every env step of the plan and ``per_step`` points between, obstacles predicted."""
    track = predict_centers(inst.centers, inst.velocities, inst.radii, config.n_steps, config.workspace_half_width,
                            0.0 if not np.any(inst.velocities) else np.minimum(
                                inst.radii + config.base_keepout, np.linalg.norm(inst.centers, axis=-1)))
    w = np.arange(per_step) / per_step
    fine = (plan.steps[:-1, None] * (1 - w[None, :, None]) + plan.steps[1:, None] * w[None, :, None]).reshape(-1, 6)
    fine = np.concatenate((fine, plan.steps[-1:]))
    times = np.arange(fine.shape[0]) / per_step
    centers = _centers_at(track, times)
    clear = clearances_batch(joint_positions_batch(fine, LENGTHS), centers,
                             np.broadcast_to(inst.radii, centers.shape[:2]))
    return float(clear.min())


@pytest.fixture(scope="module")
def trap_instances():
    rng = np.random.default_rng(2024)
    static = [sample_trap_instance(rng, ARM)[0] for _ in range(4)]
    moving = [sample_trap_instance(rng, ARM, TrapSampling(speed_range=(0.05, 0.2)))[0] for _ in range(2)]
    return static + moving


def test_failure_scenario_plan_is_feasible_and_collision_free_by_an_exact_check():
    config = PlannerConfig()
    inst = NAMED_SCENARIOS["failure"]
    plan = plan_instance(inst, config)
    assert plan.feasible and plan.collision_free and plan.goal_reached and plan.speed_ok
    assert _exact_min_clearance(plan, inst, config) > 0
    assert np.linalg.norm(joint_positions_batch(plan.steps[-1:], LENGTHS)[0, -1] - inst.goal) <= 0.05
    assert np.all(np.abs(np.diff(plan.steps, axis=0)) <= config.max_joint_speed + 1e-9)
    np.testing.assert_allclose(plan.steps[0], inst.q0, atol=1e-3)
    assert plan.iterations >= 1 and plan.solve_time > 0 and np.isfinite(plan.cost)


def test_trap_plans_are_collision_free_by_an_exact_check(trap_instances):
    config = PlannerConfig()
    feasible = 0
    for inst in trap_instances:
        plan = plan_instance(inst, config)
        if plan.feasible:
            feasible += 1
            assert _exact_min_clearance(plan, inst, config) > 0
            assert abs(plan.min_clearance - _exact_min_clearance(plan, inst, config, 4)) < 1e-9
    assert feasible >= len(trap_instances) - 1


def test_same_seed_same_plan(trap_instances):
    inst = trap_instances[0]
    first = plan_instance(inst, PlannerConfig(seed=7, stop_at_first_feasible=False, n_initialisations=6))
    second = plan_instance(inst, PlannerConfig(seed=7, stop_at_first_feasible=False, n_initialisations=6))
    np.testing.assert_array_equal(first.states, second.states)
    assert first.cost == second.cost and first.initialisation == second.initialisation


@pytest.mark.parametrize("case", ["out_of_reach", "goal_in_obstacle"])
def test_infeasible_instances_come_back_infeasible_without_nan(case):
    q0 = np.deg2rad([60.0, 0, 0, -30, 0, -30])
    if case == "out_of_reach":
        goal, centers, radii = np.array([13.0, 0.0]), np.array([[0.0, 6.0]]), np.array([0.5])
    else:
        goal, centers, radii = np.array([5.0, -5.0]), np.array([[5.0, -5.0]]), np.array([1.0])
    plan = plan_trajectory(q0, goal, centers, radii, config=PlannerConfig(n_initialisations=3, max_iterations=20))
    assert not plan.feasible
    assert (not plan.goal_reached) if case == "out_of_reach" else (not plan.collision_free or not plan.goal_reached)
    assert np.all(np.isfinite(plan.states)) and np.isfinite(plan.goal_error) and not np.isnan(plan.min_clearance)


def test_no_obstacles_gives_a_feasible_plan():
    plan = plan_trajectory(np.zeros(6), np.array([4.0, 4.0]), np.zeros((0, 2)), np.zeros(0))
    assert plan.feasible and plan.min_clearance == np.inf


@pytest.mark.parametrize("kwargs, match", [
    ({"q0": np.zeros(5)}, "q0"), ({"goal": np.array([np.nan, 0.0])}, "goal"),
    ({"centers": np.zeros((1, 3))}, "centers"), ({"radii": np.array([-1.0])}, "radii"),
])
def test_bad_input_raises_value_error(kwargs, match):
    args = {"q0": np.zeros(6), "goal": np.array([3.0, 3.0]), "centers": np.zeros((1, 2)), "radii": np.array([0.5])}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        plan_trajectory(**args)


@pytest.mark.parametrize("field, value", [("n_intervals", 0), ("safety_margin", -1.0), ("speed_fraction", 1.5),
                                          ("max_joint_speed", float("nan")), ("steps_per_state", 1.5)])
def test_bad_config_raises_value_error(field, value):
    with pytest.raises(ValueError, match=field):
        PlannerConfig(**{field: value})


def test_predicted_obstacles_are_the_envs():
    env = gym.make("RedundantAvoid-v0", scenario="trap_moving", obstacle_speed_range=(0.5, 0.8))
    env.reset(seed=11)
    task = env.unwrapped.task
    centers, velocities, radii, keepout = (task.centers[0].copy(), task.velocities[0].copy(), task.radii[0].copy(),
                                           task.keepout[0].copy())
    track = predict_centers(centers, velocities, radii, 60, 15.0, keepout)
    for t in range(1, 61):
        env.step(np.zeros(6, dtype=np.float32))
        np.testing.assert_allclose(task.centers[0], track[t], atol=1e-12)
    env.close()


# ----------------------------------------------------------------------------------------------------------
# The trap protocol
# ----------------------------------------------------------------------------------------------------------

def test_trap_instances_are_seeded_feasible_and_in_the_way():
    first = [sample_trap_instance(np.random.default_rng(5), ARM)[0] for _ in range(2)]
    np.testing.assert_array_equal(first[0].centers, first[1].centers)
    rng = np.random.default_rng(9)
    sampling = TrapSampling(placements=("base_goal",))
    for _ in range(30):
        inst, rejected = sample_trap_instance(rng, ARM, sampling)
        assert rejected >= 0
        batch = type(inst)(inst.q0[None], inst.goal[None], inst.centers[None], inst.velocities[None],
                           inst.radii[None])
        assert _is_feasible_one(ARM, batch, StrictSampling())
        goal = inst.goal
        u = float(np.dot(inst.centers[0], goal) / np.dot(goal, goal))
        axis = goal / np.linalg.norm(goal)
        off = abs(float(axis[0] * inst.centers[0, 1] - axis[1] * inst.centers[0, 0]))
        assert 0.35 - 1e-9 <= u <= 0.75 + 1e-9 and off <= 0.5 + 1e-9
        assert 4.0 <= np.linalg.norm(goal) <= 10.5 and 0.5 <= inst.radii[0] <= 1.0
        assert not inst.velocities.any()


def test_env_trap_scenarios():
    env = gym.make("RedundantAvoid-v0", scenario="trap")
    _, info = env.reset(seed=3)
    assert scenario_name(info["scenario"]) == "trap" and info["infeasible_draws"] >= 0
    assert not env.unwrapped.task.velocities.any()
    _, info = env.reset(seed=3, options={"scenario": "trap_moving"})
    speed = np.linalg.norm(env.unwrapped.task.velocities[0], axis=-1)
    assert np.all((speed >= 0.05 - 1e-12) & (speed <= 0.2 + 1e-12))
    env.close()
    env = gym.make("RedundantAvoid-v0", scenario="trap", n_obstacles=3)
    env.reset(seed=0)
    assert env.unwrapped.task.active[0].sum() == 3
    env.close()


def test_trap_sampling_rejects_bad_settings():
    with pytest.raises(ValueError, match="placements"):
        TrapSampling(placements=("nowhere",))
    with pytest.raises(ValueError, match="radius_range"):
        TrapSampling(radius_range=(1.0, 0.5))
