"""The oracle's closed-loop certificate: the trajectory the env executed under the replanning planner, re-checked
exactly (``agents.policies.planner.closed_loop_certificate``, ``redundant_avoid_env.planning.check_trajectory``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from agents.policies.planner import (
    Certification,
    certify_episodes,
    closed_loop_certificate,
    episode_instances,
    run_planner_on_instance,
    success_over_certified,
)
from redundant_avoid_env import LEVELS
from redundant_avoid_env.arm import joint_positions_batch
from redundant_avoid_env.obstacles import keepout_radii
from redundant_avoid_env.planning import CERTIFY_CONFIG, check_trajectory, predict_centers

TRAP = {"scenario": "trap"}
ENV_GOAL_TOLERANCE = 0.1  # the env's default success distance


@pytest.fixture(scope="module")
def trap_case():
    instance = episode_instances(2, seed=5, env_kwargs=TRAP, n_envs=1)[0]
    return instance, closed_loop_certificate(instance, TRAP)


def test_certifies_a_solvable_trap_and_its_trajectory_is_recheckable(trap_case):
    instance, cert = trap_case
    assert cert.feasible and cert.collision_free and cert.goal_reached and cert.speed_ok and cert.starts_at_q0
    assert cert.min_clearance > 0 and cert.goal_error <= ENV_GOAL_TOLERANCE
    # Anyone can re-check the certificate from the instance and the stored trajectory alone.
    again = check_trajectory(cert.steps, instance, goal_tolerance=ENV_GOAL_TOLERANCE)
    assert again.feasible and again.min_clearance == pytest.approx(cert.min_clearance)
    # Wrapped angles (as an observation gives them) are the same trajectory.
    wrapped = np.mod(cert.steps + np.pi, 2 * np.pi) - np.pi
    assert check_trajectory(wrapped, instance, goal_tolerance=ENV_GOAL_TOLERANCE).feasible
    # The same tolerance as the offline certificate's (0.05) is stricter: the env stops at 0.1.
    assert check_trajectory(cert.steps, instance, goal_tolerance=1e-9).goal_reached is False


def test_rejects_a_trajectory_that_collides(trap_case):
    instance, cert = trap_case
    # An obstacle parked on the middle link's midpoint at the trajectory's middle step.
    middle = cert.steps[cert.n_steps // 2]
    joints = joint_positions_batch(middle[None], np.full(6, 2.0))[0]
    blocker = dataclasses.replace(instance, centers=np.vstack((instance.centers, (joints[2] + joints[3]) / 2)),
                                  velocities=np.vstack((instance.velocities, np.zeros(2))),
                                  radii=np.append(instance.radii, 0.2))
    check = check_trajectory(cert.steps, blocker, goal_tolerance=ENV_GOAL_TOLERANCE)
    assert not check.collision_free and not check.feasible and check.min_clearance < 0


def test_rejects_a_collision_between_env_steps():
    # One link sweeps through a small static obstacle between two env steps: both steps are clear, the 4
    # points per step are not.
    q_a, q_b = np.zeros(6), np.zeros(6)
    q_a[0], q_b[0] = 0.1, -0.1
    tip = joint_positions_batch(np.zeros((1, 6)), np.full(6, 2.0))[0, 1]  # the first joint at q = 0
    instance = episode_instances(1, seed=0, env_kwargs=TRAP, n_envs=1)[0]
    instance = dataclasses.replace(instance, q0=q_a, centers=tip[None], velocities=np.zeros((1, 2)),
                                   radii=np.array([0.05]))
    steps = np.stack((q_a, q_b))
    at_steps = check_trajectory(steps, instance, goal_tolerance=100.0, check_resolution=1)
    assert at_steps.collision_free and at_steps.min_clearance > 0.1  # clear at both env steps
    check = check_trajectory(steps, instance, goal_tolerance=100.0)
    assert not check.collision_free and not check.feasible and check.min_clearance < 0


def test_rejects_speeding_a_wrong_start_and_a_short_trajectory(trap_case):
    instance, cert = trap_case
    fast = cert.steps.copy()
    fast[1:, 0] += 0.5  # a jump of 0.5 rad in one step
    assert not check_trajectory(fast, instance, goal_tolerance=ENV_GOAL_TOLERANCE).speed_ok
    shifted = cert.steps + 0.01
    assert not check_trajectory(shifted, instance, goal_tolerance=ENV_GOAL_TOLERANCE).starts_at_q0
    short = cert.steps[: max(cert.n_steps // 3, 1)]
    assert not check_trajectory(short, instance, goal_tolerance=ENV_GOAL_TOLERANCE).goal_reached


def test_the_check_moves_obstacles_as_the_env_did():
    kwargs = dict(LEVELS["RedundantAvoidLevel2-v0"].kwargs)
    instance = episode_instances(1, seed=11, env_kwargs=kwargs, n_envs=1)[0]
    joints, centers, _ = run_planner_on_instance(instance, kwargs, max_steps=40)
    keepout = keepout_radii(instance.centers, instance.radii, kwargs["base_keepout"])
    track = predict_centers(instance.centers, instance.velocities, instance.radii, joints.shape[0] - 1, 15.0,
                            keepout)
    np.testing.assert_allclose(track, centers, atol=1e-12)


def test_bad_trajectories_raise_value_error(trap_case):
    instance, cert = trap_case
    with pytest.raises(ValueError, match="steps"):
        check_trajectory(cert.steps[:, :3], instance)
    with pytest.raises(ValueError, match="steps"):
        check_trajectory(np.full((3, 6), np.nan), instance)
    with pytest.raises(ValueError, match="check_resolution"):
        check_trajectory(cert.steps, instance, check_resolution=0)


def test_certify_episodes_counts_each_certificate():
    certs = certify_episodes(2, seed=5, env_kwargs=TRAP, n_envs=1, config=CERTIFY_CONFIG.with_(n_initialisations=4))
    assert all(isinstance(c, Certification) and c.closed_loop is not None for c in certs)
    summary = success_over_certified(np.array([True, False]), certs)
    assert summary["certified"] == sum(c.feasible for c in certs)
    assert summary["certified_offline"] == sum(c.plan.feasible for c in certs)
    assert summary["certified_closed_loop"] == sum(c.closed_loop.feasible for c in certs)
    assert summary["closed_loop_checked"] == 2
    offline_only = certify_episodes(2, seed=5, env_kwargs=TRAP, n_envs=1, closed_loop=False,
                                    config=CERTIFY_CONFIG.with_(n_initialisations=4))
    assert all(c.closed_loop is None and c.feasible == c.plan.feasible for c in offline_only)


def test_variants_are_tried_in_turn_until_one_passes(trap_case, monkeypatch: pytest.MonkeyPatch):
    import agents.policies.planner as planner

    instance, cert = trap_case
    calls = []
    failed = dataclasses.replace(cert, feasible=False, collision_free=False)

    def fake(instance, env_kwargs, max_steps, check_resolution, seed=0, **options):
        calls.append({"seed": seed, **options})
        return cert if options.get("safety_clearance") == 0.15 else failed

    monkeypatch.setattr(planner, "_closed_loop_once", fake)
    variants = ({}, {"safety_clearance": 0.15}, {"seed": 1})
    assert closed_loop_certificate(instance, TRAP, variants=variants) is cert
    assert calls == [{"seed": 0}, {"seed": 0, "safety_clearance": 0.15}]  # stops at the first that passes
    calls.clear()
    assert closed_loop_certificate(instance, TRAP, variants=({}, {"seed": 1})) is failed
    assert calls == [{"seed": 0}, {"seed": 1}]
    assert planner.CLOSED_LOOP_VARIANTS[0] == {}  # the plain planner first
