"""Tests of ``redundant_avoid_env.scenarios`` (named scenarios, the two random protocols) and
``redundant_avoid_env.obstacles`` (obstacle motion)."""

from __future__ import annotations

import numpy as np
import pytest

from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.controller import NullSpaceController
from redundant_avoid_env.evaluation import rollout_strict
from redundant_avoid_env.obstacles import advance_obstacles
from redundant_avoid_env.scenarios import (
    NAMED_SCENARIOS,
    REPORT_COLLISION_DISTANCE,
    SCENARIO_NAMES,
    Instance,
    StrictSampling,
    is_feasible,
    named_scenario,
    sample_report_instances,
    sample_strict_instance,
)

# The report's values (module table / report section 3), typed in independently of the module.
EXPECTED = {
    "free": ((20.0, 20.0), (0.0, 0.0), (2.5, -7.5)),
    "arm_blocked": ((0.0, -2.5), (0.0, 0.0), (2.5, -7.5)),
    "on_path": ((2.0, -5.0), (0.0, 0.0), (2.5, -7.5)),
    "moving": ((-2.5, -5.0), (-0.06, 0.12), (2.5, -7.5)),
    "moving_crossing": ((7.5, -2.5), (-0.12, -0.12), (2.5, -7.5)),
    "failure": ((0.0, 2.5), (0.0, 0.0), (7.5, 5.0)),
}


def batch_of(instances: list[Instance]) -> Instance:
    return Instance(*(np.stack([getattr(i, f) for i in instances]) for f in ("q0", "goal", "centers", "velocities",
                                                                           "radii")))


# ----------------------------------------------------------------------------------------------------------
# Named scenarios
# ----------------------------------------------------------------------------------------------------------


def test_named_scenarios_are_the_reports():
    assert set(NAMED_SCENARIOS) == set(EXPECTED)
    assert set(SCENARIO_NAMES) == set(EXPECTED) | {"random"}
    for name, (center, velocity, goal) in EXPECTED.items():
        inst = named_scenario(name)
        assert inst.name == name
        np.testing.assert_allclose(np.rad2deg(inst.q0), [60, 0, 0, -30, 0, -30], atol=1e-12)
        np.testing.assert_array_equal(inst.goal, goal)
        assert inst.centers.shape == (1, 2) and inst.velocities.shape == (1, 2) and inst.radii.shape == (1,)
        np.testing.assert_array_equal(inst.centers[0], center)
        np.testing.assert_array_equal(inst.velocities[0], velocity)
        assert inst.radii[0] == 0.5  # diameter 1.0
        assert inst.n_obstacles == 1


@pytest.mark.parametrize("name", ["", "random", "Free", "scenario_1"])
def test_unknown_scenario_raises(name):
    with pytest.raises(ValueError, match="scenario"):
        named_scenario(name)


@pytest.fixture(scope="module")
def named_rollout(arm):
    names = list(NAMED_SCENARIOS)
    results = rollout_strict(arm, NullSpaceController(arm), batch_of([named_scenario(n) for n in names]), frames=200)
    return {name: i for i, name in enumerate(names)}, results


@pytest.mark.parametrize("name", [n for n in EXPECTED if n != "failure"])
def test_named_scenarios_reach_goal_without_collision(named_rollout, name):
    index, results = named_rollout
    i = index[name]
    assert results.reached[i] and not results.collided[i] and results.success[i]
    assert 0 < results.steps_to_goal[i] <= 200
    assert results.final_distance[i] < 0.1
    assert results.min_clearance[i] > 0


def test_named_scenarios_match_a_plain_loop(arm, named_rollout):
    # the batched rollout against a direct per-scenario loop of the controller's single-call API
    index, results = named_rollout
    ctl = NullSpaceController(arm)
    for name in ("arm_blocked", "moving"):
        inst = named_scenario(name)
        q, centers = inst.q0.copy(), inst.centers.copy()
        lowest, arrived = np.inf, -1
        for frame in range(1, 201):
            q = q + ctl.joint_velocity(q, inst.goal, centers, inst.radii, inst.velocities)
            centers = centers + inst.velocities  # no wall is hit in these scenarios within 200 frames
            lowest = min(lowest, arm.clearances(q, centers, inst.radii).min())
            if np.linalg.norm(arm.joint_positions(q)[-1] - inst.goal) < 0.1:
                arrived = frame
                break
        assert arrived == results.steps_to_goal[index[name]]
        assert lowest == pytest.approx(results.min_clearance[index[name]], abs=1e-9)


def test_failure_scenario_stalls_safely(arm, named_rollout):
    # Observed (and as in the report's Figure 6): the arm is held off the obstacle at about the safety distance and
    # never collides, but it cannot get round it to the goal in 200 frames.
    index, results = named_rollout
    i = index["failure"]
    inst = named_scenario("failure")
    start = np.linalg.norm(arm.joint_positions(inst.q0)[-1] - inst.goal)
    assert not results.collided[i]
    assert not results.reached[i] and results.steps_to_goal[i] == -1
    assert results.min_clearance[i] > 0.3
    assert 0.5 < results.final_distance[i] < start  # progress, but stuck well outside the tolerance


# ----------------------------------------------------------------------------------------------------------
# The report protocol
# ----------------------------------------------------------------------------------------------------------


def test_report_sampling_grid_and_ranges():
    inst = sample_report_instances(np.random.default_rng(0), 2000)
    assert inst.q0.shape == (2000, 6) and inst.goal.shape == (2000, 2)
    assert inst.centers.shape == (2000, 1, 2) and inst.velocities.shape == (2000, 1, 2)
    assert inst.radii.shape == (2000, 1)
    degrees = np.rad2deg(inst.q0)
    np.testing.assert_allclose(degrees, np.round(degrees), atol=1e-9)
    assert degrees.min() >= -180 - 1e-9 and degrees.max() < 180 - 0.5
    assert degrees.min() < -179 + 1e-9 and degrees.max() > 178.5  # the whole range is used
    for coords in (inst.goal, inst.centers):
        tenths = coords * 10
        np.testing.assert_allclose(tenths, np.round(tenths), atol=1e-9)
        assert coords.min() >= -10.0 and coords.max() < 10.0 - 0.05
    np.testing.assert_array_equal(inst.velocities, 0.0)
    np.testing.assert_array_equal(inst.radii, REPORT_COLLISION_DISTANCE)
    assert len(np.unique(inst.goal[:, 0])) > 150  # ~200 grid values


def test_report_sampling_deterministic_per_seed():
    a = sample_report_instances(np.random.default_rng(42), 50)
    b = sample_report_instances(np.random.default_rng(42), 50)
    c = sample_report_instances(np.random.default_rng(43), 50)
    for field in ("q0", "goal", "centers", "velocities", "radii"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not np.array_equal(a.q0, c.q0) and not np.array_equal(a.goal, c.goal)
    assert not np.array_equal(a.centers, c.centers)


# ----------------------------------------------------------------------------------------------------------
# The strict protocol
# ----------------------------------------------------------------------------------------------------------


def strict_draws(arm: PlanarArm, seed: int, sampling: StrictSampling, n: int) -> list[tuple[Instance, int]]:
    rng = np.random.default_rng(seed)
    return [sample_strict_instance(rng, arm, sampling) for _ in range(n)]


@pytest.mark.parametrize("sampling", [StrictSampling(), StrictSampling(n_obstacles=3, speed_range=(0.05, 0.2)),
                                      StrictSampling(radius=1.0, goal_margin=1.0, start_clearance=0.6)],
                         ids=["default", "three-moving", "tight"])
def test_strict_instances_are_feasible(arm, sampling):
    draws = strict_draws(arm, 1, sampling, 40)
    k = sampling.n_obstacles
    for inst, rejected in draws:
        assert isinstance(rejected, int) and rejected >= 0
        assert inst.q0.shape == (6,) and inst.goal.shape == (2,)
        assert inst.centers.shape == (k, 2) and inst.velocities.shape == (k, 2) and inst.radii.shape == (k,)
        batch = batch_of([inst])
        assert is_feasible(arm, batch, sampling)[0]
        # the criteria, independently (GTSAM clearances)
        goal_norm = np.linalg.norm(inst.goal)
        assert goal_norm <= arm.reach - sampling.goal_margin
        assert np.all(arm.clearances(inst.q0, inst.centers, inst.radii) >= sampling.start_clearance)
        assert np.all(np.linalg.norm(inst.centers - inst.goal, axis=1) - inst.radii >= sampling.goal_clearance)
        assert np.all(np.linalg.norm(inst.centers, axis=1) - inst.radii >= sampling.base_clearance)
        assert np.all(np.abs(inst.goal) <= sampling.coordinate_range)
        assert np.all(np.abs(inst.centers) <= sampling.coordinate_range)
        assert np.all(np.abs(inst.q0) <= np.pi)
        np.testing.assert_array_equal(inst.radii, sampling.radius)
        speed = np.linalg.norm(inst.velocities, axis=1)
        lo, hi = sampling.speed_range
        assert np.all((speed >= lo - 1e-12) & (speed <= hi + 1e-12))
    assert sum(r for _, r in draws) > 0  # the random draws do get rejected sometimes


def test_strict_sampling_deterministic_per_seed(arm):
    sampling = StrictSampling(n_obstacles=2, speed_range=(0.0, 0.1))
    a, b, c = strict_draws(arm, 7, sampling, 10), strict_draws(arm, 7, sampling, 10), strict_draws(arm, 8, sampling, 10)
    for (x, rx), (y, ry) in zip(a, b, strict=True):
        assert rx == ry
        for field in ("q0", "goal", "centers", "velocities", "radii"):
            np.testing.assert_array_equal(getattr(x, field), getattr(y, field))
    assert not np.array_equal(a[0][0].q0, c[0][0].q0)
    assert not np.array_equal(np.stack([x.goal for x, _ in a]), np.stack([x.goal for x, _ in c]))


def test_strict_static_by_default(arm):
    for inst, _ in strict_draws(arm, 3, StrictSampling(), 10):
        np.testing.assert_array_equal(inst.velocities, 0.0)


def test_is_feasible_rejects_each_violation(arm):
    sampling = StrictSampling()
    q0 = np.zeros(6)  # stretched along +y
    good = Instance(q0, np.array([5.0, 0.0]), np.array([[-6.0, -6.0]]), np.zeros((1, 2)), np.array([0.5]))
    bad = {
        "goal_out_of_reach": Instance(q0, np.array([0.0, -11.7]), good.centers, good.velocities, good.radii),
        "start_collision": Instance(q0, good.goal, np.array([[0.5, 6.0]]), good.velocities, good.radii),
        "start_too_close": Instance(q0, good.goal, np.array([[0.75, 6.0]]), good.velocities, good.radii),
        "goal_covered": Instance(q0, good.goal, np.array([[5.8, 0.0]]), good.velocities, good.radii),
        "base_covered": Instance(q0, good.goal, np.array([[-0.9, -0.2]]), good.velocities, good.radii),
    }
    batch = batch_of([good, *bad.values()])
    np.testing.assert_array_equal(is_feasible(arm, batch, sampling), [True] + [False] * len(bad))


def test_strict_sampling_gives_up_with_runtime_error(arm):
    impossible = StrictSampling(goal_margin=11.9, max_attempts=20)  # goal within 0.1 of the base
    with pytest.raises(RuntimeError, match="no feasible instance"):
        sample_strict_instance(np.random.default_rng(0), arm, impossible)


@pytest.mark.parametrize("kwargs,field", [
    ({"n_obstacles": -1}, "n_obstacles"),
    ({"n_obstacles": 17}, "n_obstacles"),
    ({"n_obstacles": 1.5}, "n_obstacles"),
    ({"radius": 0.0}, "radius"),
    ({"radius": np.nan}, "radius"),
    ({"speed_range": (0.2, 0.1)}, "speed_range"),
    ({"speed_range": (-0.1, 0.1)}, "speed_range"),
    ({"speed_range": (0.0, 1.5)}, "speed_range"),
    ({"goal_margin": -0.1}, "goal_margin"),
    ({"start_clearance": np.inf}, "start_clearance"),
    ({"goal_clearance": -1.0}, "goal_clearance"),
    ({"base_clearance": np.nan}, "base_clearance"),
    ({"coordinate_range": 0.0}, "coordinate_range"),
])
def test_strict_sampling_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field} "):
        StrictSampling(**kwargs)


# ----------------------------------------------------------------------------------------------------------
# Obstacle motion
# ----------------------------------------------------------------------------------------------------------


def test_static_obstacle_stays_and_moving_one_moves_by_its_velocity():
    centers = np.array([[[1.0, 2.0], [3.0, -4.0]]])
    velocities = np.array([[[0.0, 0.0], [0.1, -0.2]]])
    radii = np.array([[0.5, 0.5]])
    moved, new_velocities = advance_obstacles(centers, velocities, radii, 15.0)
    np.testing.assert_array_equal(moved[0, 0], centers[0, 0])
    np.testing.assert_allclose(moved[0, 1], centers[0, 1] + velocities[0, 1], atol=1e-15)
    np.testing.assert_array_equal(new_velocities, velocities)
    # inputs are not modified in place
    np.testing.assert_array_equal(centers, [[[1.0, 2.0], [3.0, -4.0]]])


def test_static_obstacle_outside_the_box_stays_put():
    centers = np.array([[[20.0, 20.0]]])
    moved, velocities = advance_obstacles(centers, np.zeros((1, 1, 2)), np.array([[0.5]]), 15.0)
    np.testing.assert_array_equal(moved, centers)
    np.testing.assert_array_equal(velocities, 0.0)


@pytest.mark.parametrize("axis,sign", [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)])
def test_wall_bounce_mirrors_and_flips_one_component(axis, sign):
    w, r = 15.0, 0.5
    center = np.zeros(2)
    center[axis] = sign * 14.3
    velocity = np.array([0.3, 0.1]) if axis == 0 else np.array([0.1, 0.3])
    velocity[axis] = sign * 0.5
    moved, new_velocity = advance_obstacles(center[None, None], velocity[None, None], np.array([[r]]), w)
    expected = center + velocity
    expected[axis] = sign * (2 * (w - r) - abs(expected[axis]))  # mirrored about the limit w - r
    np.testing.assert_allclose(moved[0, 0], expected, atol=1e-12)
    flipped = velocity.copy()
    flipped[axis] = -flipped[axis]
    np.testing.assert_array_equal(new_velocity[0, 0], flipped)


def test_discs_stay_inside_the_workspace_over_many_steps():
    rng = np.random.default_rng(30)
    n, k, w = 50, 4, 15.0
    radii = rng.uniform(0.2, 1.5, (n, k))
    centers = rng.uniform(-1, 1, (n, k, 2)) * (w - radii)[..., None]
    velocities = rng.uniform(-1.0, 1.0, (n, k, 2))
    speed = np.linalg.norm(velocities, axis=-1)
    bounced = np.zeros((n, k), bool)
    for _ in range(300):
        new_centers, new_velocities = advance_obstacles(centers, velocities, radii, w)
        assert np.all(np.abs(new_centers) + radii[..., None] <= w + 1e-9)
        # a bounce flips whole components, never changes the speed
        np.testing.assert_allclose(np.abs(new_velocities), np.abs(velocities), atol=0)
        bounced |= np.any(new_velocities != velocities, axis=-1)
        centers, velocities = new_centers, new_velocities
    np.testing.assert_allclose(np.linalg.norm(velocities, axis=-1), speed, atol=1e-15)
    assert bounced.mean() > 0.9


def test_base_keepout_reflects_obstacle_heading_into_the_base():
    keepout = 1.5
    centers = np.array([[[6.0, 0.0], [0.0, -6.0], [4.0, 4.3]]])
    velocities = np.array([[[-0.3, 0.0], [0.05, 0.25], [-0.2, -0.21]]])
    radii = np.full((1, 3), 0.5)
    start_velocities = velocities.copy()
    closest = np.full(3, np.inf)
    for _ in range(400):
        centers, velocities = advance_obstacles(centers, velocities, radii, 15.0, keepout)
        closest = np.minimum(closest, np.linalg.norm(centers[0], axis=-1))
        assert np.all(np.abs(centers) + 0.5 <= 15.0 + 1e-9)
    assert np.all(closest >= keepout - 1e-9)
    assert np.all(closest < keepout + 0.35)  # they did reach the keep-out disc and bounced off it
    np.testing.assert_allclose(np.linalg.norm(velocities[0], axis=-1), np.linalg.norm(start_velocities[0], axis=-1),
                               atol=1e-12)


def test_base_keepout_head_on_reverses_velocity():
    centers = np.array([[[2.2, 0.0]]])
    velocities = np.array([[[-0.5, 0.0]]])
    radii = np.array([[0.5]])
    moved, new_velocities = advance_obstacles(centers, velocities, radii, 15.0, 2.0)
    np.testing.assert_allclose(moved[0, 0], [2.0, 0.0], atol=1e-12)  # put back on the keep-out circle
    np.testing.assert_allclose(new_velocities[0, 0], [0.5, 0.0], atol=1e-12)
    # per-obstacle keep-out of 0 disables it; static obstacles are never moved by it
    keepout = np.array([[0.0]])
    moved, _ = advance_obstacles(centers, velocities, radii, 15.0, keepout)
    np.testing.assert_allclose(moved[0, 0], [1.7, 0.0], atol=1e-12)
    static, _ = advance_obstacles(np.array([[[0.5, 0.0]]]), np.zeros((1, 1, 2)), radii, 15.0, 2.0)
    np.testing.assert_array_equal(static, [[[0.5, 0.0]]])


def test_single_candidate_feasibility_matches_the_batched_check(arm):
    from oracle.scenarios import draw_candidates as _draw_candidates

    from redundant_avoid_env.scenarios import _is_feasible_one

    rng = np.random.default_rng(5)
    for k in (1, 3):
        sampling = StrictSampling(n_obstacles=k)
        decisions = []
        for _ in range(3000):
            candidate = _draw_candidates(rng, 1, 6, sampling)
            fast = _is_feasible_one(arm, candidate, sampling)
            assert fast == bool(is_feasible(arm, candidate, sampling)[0])
            decisions.append(fast)
        assert 0 < sum(decisions) < len(decisions)  # both outcomes were exercised
