"""Tests of ``redundant_avoid_env.evaluation``: the two rollout protocols and their summary."""

from __future__ import annotations

import numpy as np
import pytest

from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController
from redundant_avoid_env.evaluation import EpisodeResults, rollout_report, rollout_strict
from redundant_avoid_env.scenarios import (
    REPORT_COLLISION_DISTANCE,
    Instance,
    StrictSampling,
    sample_report_instances,
    sample_strict_instance,
)

ARM = PlanarArm()
FIELDS = ("success", "collided", "reached", "min_clearance", "steps_to_goal", "path_length", "smoothness",
          "final_distance")
SUMMARY_KEYS = {"episodes", "success_rate", "collision_rate", "not_reached_rate", "table", "mean_min_clearance",
                "mean_steps_to_goal", "mean_path_length", "mean_smoothness"}
TABLE_KEYS = {"collision_and_not_reached", "collision_and_reached", "no_collision_and_not_reached", "success"}


def report_controller(alpha: float = 1.5) -> NullSpaceController:
    # report instances have radius REPORT_COLLISION_DISTANCE: the 1.2 trigger is then a clearance of 0.2
    return NullSpaceController(ARM, ControllerConfig.report(alpha, obstacle_radius=REPORT_COLLISION_DISTANCE))


def strict_instances(seed: int, n: int, sampling: StrictSampling) -> Instance:
    rng = np.random.default_rng(seed)
    draws = [sample_strict_instance(rng, ARM, sampling)[0] for _ in range(n)]
    return Instance(*(np.stack([getattr(d, f) for d in draws]) for f in ("q0", "goal", "centers", "velocities",
                                                                       "radii")))


def row(instances: Instance, i: int) -> Instance:
    return Instance(instances.q0[i:i + 1], instances.goal[i:i + 1], instances.centers[i:i + 1],
                    instances.velocities[i:i + 1], instances.radii[i:i + 1])


def repeat(instances: Instance, i: int, n: int) -> Instance:
    return Instance(*(np.repeat(getattr(instances, f)[i:i + 1], n, axis=0) for f in ("q0", "goal", "centers",
                                                                                      "velocities", "radii")))


@pytest.fixture(scope="module")
def report_batch() -> Instance:
    return sample_report_instances(np.random.default_rng(2024), 20)


@pytest.fixture(scope="module")
def strict_batch() -> Instance:
    # crowded and moving, so that episodes do meet their obstacles (some collide)
    return strict_instances(2024, 20, StrictSampling(n_obstacles=4, radius=1.2, speed_range=(0.05, 0.2)))


@pytest.fixture(scope="module")
def report_results(report_batch) -> EpisodeResults:
    return rollout_report(ARM, report_controller(), report_batch, frames=200)


@pytest.fixture(scope="module")
def strict_results(strict_batch) -> EpisodeResults:
    return rollout_strict(ARM, NullSpaceController(ARM), strict_batch, frames=200, base_keepout=1.0)


def check_results_consistent(results: EpisodeResults, n: int) -> None:
    for field in FIELDS:
        assert getattr(results, field).shape == (n,), field
    assert results.episodes == n
    np.testing.assert_array_equal(results.success, results.reached & ~results.collided)
    assert np.all(np.isfinite(results.final_distance)) and np.all(results.final_distance >= 0)
    assert np.all(results.path_length >= 0) and np.all(results.smoothness >= 0)
    summary = results.summary()
    assert SUMMARY_KEYS <= set(summary)
    assert summary["episodes"] == n
    table = summary["table"]
    assert set(table) == TABLE_KEYS
    assert sum(table.values()) == n
    assert table["success"] == int(results.success.sum())
    assert table["collision_and_reached"] == int((results.collided & results.reached).sum())
    assert summary["success_rate"] == pytest.approx(results.success.mean())
    assert summary["collision_rate"] == pytest.approx(results.collided.mean())
    assert summary["not_reached_rate"] == pytest.approx(1 - results.reached.mean())
    assert summary["success_rate"] == pytest.approx(table["success"] / n)
    assert summary["mean_path_length"] == pytest.approx(results.path_length.mean())


def test_report_rollout_shapes_and_summary(report_results, report_batch):
    check_results_consistent(report_results, 20)
    # Table 1's rule: reached means within 0.1 of the goal at the last frame
    np.testing.assert_array_equal(report_results.reached, report_results.final_distance < 0.1)
    # with radius 1.0 the checked-point gap is the report's collision test: collided iff a gap went below 0
    np.testing.assert_array_equal(report_results.collided, report_results.min_clearance < 0)
    assert 0 < report_results.reached.sum()


def test_strict_rollout_shapes_and_summary(strict_results, strict_batch):
    check_results_consistent(strict_results, 20)
    # success on first arrival: reached iff a step was recorded, and the episode then stopped there
    np.testing.assert_array_equal(strict_results.reached, strict_results.steps_to_goal >= 1)
    assert np.all(strict_results.final_distance[strict_results.reached] < 0.1)
    assert np.all(strict_results.steps_to_goal[~strict_results.reached] == -1)
    np.testing.assert_array_equal(strict_results.collided, strict_results.min_clearance < 0)
    start = ARM.joint_positions_batch(strict_batch.q0)[:, -1]
    displacement = np.linalg.norm(start - strict_batch.goal, axis=1) - strict_results.final_distance
    assert np.all(strict_results.path_length >= displacement - 1e-9)  # triangle inequality
    summary = strict_results.summary()
    reached = strict_results.reached
    assert summary["mean_steps_to_goal"] == pytest.approx(strict_results.steps_to_goal[reached].mean())
    assert 0 < reached.sum()
    assert np.any(strict_results.min_clearance < 0.5) and np.any(strict_results.min_clearance > 1.5)


def test_empty_summary_is_well_defined():
    empty = EpisodeResults(*(np.zeros(0, dtype=bool) for _ in range(3)), np.zeros(0), np.zeros(0, dtype=np.int64),
                           np.zeros(0), np.zeros(0), np.zeros(0))
    summary = empty.summary()
    assert summary["episodes"] == 0 and summary["success_rate"] == 0.0 and sum(summary["table"].values()) == 0


@pytest.mark.parametrize("protocol", ["report", "strict"])
def test_identical_instances_give_identical_results(protocol, report_batch, strict_batch):
    if protocol == "report":
        results = rollout_report(ARM, report_controller(), repeat(report_batch, 3, 6), frames=80)
    else:
        results = rollout_strict(ARM, NullSpaceController(ARM), repeat(strict_batch, 3, 6), frames=80, base_keepout=1.0)
    for field in FIELDS:
        values = getattr(results, field)
        assert np.all(values == values[0]), field


@pytest.mark.parametrize("protocol", ["report", "strict"])
def test_batched_rollout_equals_episodes_alone(protocol, report_batch, strict_batch):
    # no cross-talk between the episodes of a batch (e.g. one episode's 'done' or 'near' leaking into another)
    frames = 60
    if protocol == "report":
        instances, run = report_batch, lambda inst: rollout_report(ARM, report_controller(), inst, frames=frames)
    else:
        instances = strict_batch
        run = lambda inst: rollout_strict(ARM, NullSpaceController(ARM), inst, frames=frames,  # noqa: E731
                                          base_keepout=1.0)
    chosen = list(range(0, 20, 3))
    subset = Instance(*(getattr(instances, f)[chosen] for f in ("q0", "goal", "centers", "velocities", "radii")))
    batched = run(subset)
    assert np.any(batched.min_clearance < 0.5)  # the avoiding branch was exercised in the batch
    alone = [run(row(subset, i)) for i in range(len(chosen))]
    for field in FIELDS:
        expected = np.concatenate([getattr(a, field) for a in alone])
        if getattr(batched, field).dtype == bool or field == "steps_to_goal":
            np.testing.assert_array_equal(getattr(batched, field), expected, err_msg=field)
        else:
            np.testing.assert_allclose(getattr(batched, field), expected, rtol=1e-9, atol=1e-12, err_msg=field)


def single(q0, goal, center, radius=REPORT_COLLISION_DISTANCE, velocity=(0.0, 0.0)) -> Instance:
    return Instance(np.asarray(q0, float)[None], np.asarray(goal, float)[None], np.asarray([[center]], float),
                    np.asarray([[velocity]], float), np.array([[radius]]))


def test_report_rule_counts_obstacle_at_the_base_as_collision_at_frame_0():
    # arm stretched along +y, obstacle centre 0.8 below-right of the base: only the base is within 1.0
    inst = single(np.zeros(6), (0.0, 12.0), (0.6, -0.53))
    assert np.linalg.norm(inst.centers[0, 0]) < REPORT_COLLISION_DISTANCE
    result = rollout_report(ARM, report_controller(), inst, frames=1)
    assert result.collided[0] and not result.success[0]
    # frames=1 checks frame 0 only; with the centre moved out to 1.05 there is no collision
    far = single(np.zeros(6), (0.0, 12.0), (1.05 * 0.6 / 0.8, -1.05 * 0.53 / 0.8))
    assert np.linalg.norm(far.centers[0, 0]) > REPORT_COLLISION_DISTANCE
    assert not rollout_report(ARM, report_controller(), far, frames=1).collided[0]


def test_report_rule_checks_joints_and_midpoints_not_segments():
    # centre 0.9 from link 0 but 1.03 from the base and from link 0's midpoint: the segment collides, the report's
    # points do not (frame 0 only)
    inst = single(np.zeros(6), (0.0, 12.0), (0.9, 0.5))
    segment_gap = ARM.clearances(inst.q0[0], inst.centers[0], inst.radii[0]).min()
    assert segment_gap < 0
    assert not rollout_report(ARM, report_controller(), inst, frames=1).collided[0]
    # the strict protocol's exact segment clearance does count it
    assert rollout_strict(ARM, NullSpaceController(ARM), inst, frames=1).collided[0]


def test_report_rollout_collision_is_sticky_and_success_needs_no_collision():
    # the goal is reached, but the obstacle sits over joint 1 at the start: collided, reached, not a success
    q0 = np.deg2rad([60.0, 0.0, 0.0, -30.0, 0.0, -30.0])
    joint1 = ARM.joint_positions(q0)[1]
    inst = single(q0, (2.5, -7.5), joint1 + np.array([0.0, 0.5]))
    result = rollout_report(ARM, report_controller(), inst, frames=200)
    assert result.collided[0]
    assert result.reached[0] == (result.final_distance[0] < 0.1)
    assert not result.success[0]


def test_strict_rollout_stops_at_first_arrival():
    # obstacle-free: the end-effector arrives and the episode freezes there (no later motion counted)
    q0 = np.deg2rad([60.0, 0.0, 0.0, -30.0, 0.0, -30.0])
    inst = single(q0, (2.5, -7.5), (40.0, 40.0), radius=0.5)
    short = rollout_strict(ARM, NullSpaceController(ARM), inst, frames=60)
    longer = rollout_strict(ARM, NullSpaceController(ARM), inst, frames=90)
    assert short.reached[0] and short.success[0] and not short.collided[0]
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(short, field), getattr(longer, field), err_msg=field)
