"""Tests of the controller: its compiled row functions (:mod:`redundant_avoid_env.kernels`: pseudo-inverse,
priorities, end-effector step, joint-speed limit) against independent formulas, and the null-space controller
against the report's equations (4-8) and the properties its module doc promises.

Jacobians used as references come from the GTSAM model (:meth:`PlanarArm.point_jacobian`), not from the kernels
the controller uses.
"""

from __future__ import annotations

import ast
import math
from dataclasses import MISSING, fields

import numpy as np
import pytest

from redundant_avoid_env import kernels
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController, critical_points


# Batched front ends of the row functions under test (the package calls them row by row inside its kernels).
def damped_pseudo_inverse(jacobian: np.ndarray, damping: float) -> np.ndarray:
    jacobian = np.ascontiguousarray(jacobian, dtype=np.float64)
    *batch, m, n = jacobian.shape
    flat = jacobian.reshape(-1, m, n)
    out = np.empty((flat.shape[0], n, m))
    for i, jac in enumerate(flat):
        kernels.damped_pseudo_inverse(jac, m, n, float(damping), out[i], np.empty((m, m)), np.empty((m, n)),
                                      np.empty((m, n + 1)), np.empty((m, m)))
    return out.reshape(*batch, n, m)


def null_space_projector(jacobian: np.ndarray, jacobian_pinv: np.ndarray, lam: np.ndarray | float = 1.0) -> np.ndarray:
    """``I − λ J⁺ J`` (the kernels form it inside ``combine``)."""
    lam_arr = np.asarray(lam, dtype=np.float64)
    if lam_arr.ndim:
        lam_arr = lam_arr[..., None, None]
    return np.eye(jacobian.shape[-1]) - lam_arr * (jacobian_pinv @ jacobian)


def smooth_lambda(clearance: np.ndarray, safety_distance: float, influence_distance: float) -> np.ndarray:
    return np.vectorize(kernels.smooth_lambda, otypes=[float])(clearance, safety_distance, influence_distance)


def end_effector_step(end_effector: np.ndarray, goal: np.ndarray, ee_speed: float) -> np.ndarray:
    """The step of :func:`kernels.end_effector_motion` (any arm ending at ``end_effector``)."""
    out = np.empty(np.shape(end_effector))
    for i, (ee, g) in enumerate(zip(np.reshape(end_effector, (-1, 2)), np.reshape(goal, (-1, 2)), strict=True)):
        pos = np.array([[[0.0, 0.0], [1.0, 0.5], ee]])
        step = kernels.end_effector_motion(pos, np.array([g]), 0, float(ee_speed), 0.0, 0.05, np.empty((2, 2)),
                                           np.empty((2, 2)), np.empty(2), np.empty((2, 2)), np.empty((2, 2)),
                                           np.empty((2, 3)), np.empty((2, 2)))
        out.reshape(-1, 2)[i] = step
    return out


def limit_joint_speed(joint_velocity: np.ndarray, max_joint_speed: float) -> np.ndarray:
    out = np.array(joint_velocity, dtype=np.float64)
    rows = out.reshape(-1, out.shape[-1])
    for i in range(rows.shape[0]):
        kernels.limit_joint_speed(rows, i, float(max_joint_speed))
    return out


ARM = PlanarArm()
Q_REPORT = np.deg2rad([60.0, 0.0, 0.0, -30.0, 0.0, -30.0])
FAR = np.array([[50.0, 50.0]])


def unbounded(**changes: object) -> ControllerConfig:
    """The default config without the joint-speed limit (so commands can be compared with formulas)."""
    return ControllerConfig().with_(max_joint_speed=np.inf, **changes)


def dls_reference(jac: np.ndarray, mu: float) -> np.ndarray:
    """``J^T (J J^T + mu^2 I)^-1`` for one matrix, with an explicit inverse."""
    return jac.T @ np.linalg.inv(jac @ jac.T + mu * mu * np.eye(jac.shape[0]))


def closest_on_segment(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[float, np.ndarray]:
    s = float(np.clip(np.dot(c - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0))
    return s, a + s * (b - a)


def min_clearance(q: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> float:
    return float(ARM.clearances(q, centers, radii).min())


def obstacle_near_link(rng: np.random.Generator, clearance_range: tuple[float, float], radius: float = 0.5):
    """A random configuration and an obstacle whose closest link point is on a chosen link at a chosen clearance.

    Returns ``(q, center, link, s, normal, clearance)``, ``normal`` pointing from the centre to the arm.
    """
    while True:
        q = rng.uniform(-np.pi, np.pi, 6)
        pos = ARM.joint_positions(q)
        link = int(rng.integers(0, 6))
        s = float(rng.uniform(0.15, 0.85))
        direction = pos[link + 1] - pos[link]
        normal = np.array([-direction[1], direction[0]]) / np.linalg.norm(direction) * rng.choice([-1.0, 1.0])
        clearance = float(rng.uniform(*clearance_range))
        point = pos[link] + s * direction
        center = point - normal * (radius + clearance)
        if ARM.clearances(q, center[None], [radius]).min() >= clearance - 1e-9:  # that link point is the closest
            return q, center, link, s, normal, clearance


# ----------------------------------------------------------------------------------------------------------
# damped_pseudo_inverse / null_space_projector
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("m", [1, 2, 3])
def test_damped_pinv_zero_damping_is_moore_penrose(m):
    jac = np.random.default_rng(m).normal(size=(8, m, 6))
    result = damped_pseudo_inverse(jac, 0.0)
    assert result.shape == (8, 6, m)
    for i in range(8):
        np.testing.assert_allclose(result[i], np.linalg.pinv(jac[i]), atol=1e-12)
        # Penrose conditions, independently of np.linalg.pinv
        np.testing.assert_allclose(jac[i] @ result[i] @ jac[i], jac[i], atol=1e-10)
        np.testing.assert_allclose(result[i] @ jac[i] @ result[i], result[i], atol=1e-10)


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("mu", [0.05, 0.5, 2.0])
def test_damped_pinv_matches_explicit_formula(m, mu):
    jac = np.random.default_rng(10 * m).normal(size=(8, m, 6)) * 3.0
    result = damped_pseudo_inverse(jac, mu)
    assert result.shape == (8, 6, m)
    for i in range(8):
        np.testing.assert_allclose(result[i], dls_reference(jac[i], mu), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("mu", [0.0, 0.05])
def test_damped_pinv_degenerate_jacobians_are_finite(m, mu):
    rng = np.random.default_rng(3)
    zero = np.zeros((1, m, 6))
    row = rng.normal(size=(1, 1, 6))
    rank_one = np.repeat(row, m, axis=1) * np.arange(1, m + 1)[None, :, None]  # all rows parallel
    for jac in (zero, rank_one):
        result = damped_pseudo_inverse(jac, mu)
        assert np.all(np.isfinite(result))
        expected = np.linalg.pinv(jac[0]) if mu == 0.0 else dls_reference(jac[0], mu)
        np.testing.assert_allclose(result[0], expected, atol=1e-10)
    np.testing.assert_array_equal(damped_pseudo_inverse(zero, mu), 0.0)


def test_null_space_projector_annihilates_full_rank_jacobian():
    rng = np.random.default_rng(4)
    for m in (1, 2, 3):
        jac = rng.normal(size=(5, m, 6))
        pinv = damped_pseudo_inverse(jac, 0.0)
        proj = null_space_projector(jac, pinv, 1.0)
        assert proj.shape == (5, 6, 6)
        np.testing.assert_allclose(jac @ proj, 0.0, atol=1e-12)
        np.testing.assert_allclose(proj @ proj, proj, atol=1e-12)
        np.testing.assert_allclose(proj, np.swapaxes(proj, 1, 2), atol=1e-12)
        # rank of a projector onto the null space is n - m
        assert np.all(np.round(np.trace(proj, axis1=1, axis2=2)) == 6 - m)


def test_null_space_projector_lambda_scales_per_row():
    rng = np.random.default_rng(5)
    jac = rng.normal(size=(3, 2, 6))
    pinv = damped_pseudo_inverse(jac, 0.0)
    lam = np.array([0.0, 0.5, 1.0])
    proj = null_space_projector(jac, pinv, lam)
    for i in range(3):
        np.testing.assert_allclose(proj[i], np.eye(6) - lam[i] * np.linalg.pinv(jac[i]) @ jac[i], atol=1e-12)
    np.testing.assert_allclose(proj[0], np.eye(6), atol=0)


# ----------------------------------------------------------------------------------------------------------
# smooth_lambda / end_effector_step / limit_joint_speed
# ----------------------------------------------------------------------------------------------------------


def test_smooth_lambda_values_and_limits():
    dm, di = 0.4, 1.5
    below = np.array([-3.0, -0.1, 0.0, 0.2, 0.4])
    beyond = np.array([1.5, 1.6, 10.0, np.inf])
    np.testing.assert_array_equal(smooth_lambda(below, dm, di), 1.0)
    np.testing.assert_allclose(smooth_lambda(beyond, dm, di), 0.0, atol=1e-15)
    np.testing.assert_allclose(smooth_lambda(np.array([0.5 * (dm + di)]), dm, di), 0.5, atol=1e-15)
    # a quarter of the way: 0.5 (1 + cos(pi/4))
    np.testing.assert_allclose(smooth_lambda(np.array([dm + 0.25 * (di - dm)]), dm, di),
                               0.5 * (1 + math.cos(math.pi / 4)), atol=1e-15)


def test_smooth_lambda_monotone_and_continuous():
    dm, di = 0.4, 1.5
    grid = np.linspace(-1.0, 3.0, 400_001)
    values = smooth_lambda(grid, dm, di)
    assert np.all((values >= 0.0) & (values <= 1.0))
    steps = np.diff(values)
    assert np.all(steps <= 1e-15)  # non-increasing
    step = grid[1] - grid[0]
    # Lipschitz bound of the half cosine: pi / (2 (d_i - d_m))
    assert np.max(np.abs(steps)) <= math.pi / (2 * (di - dm)) * step * (1 + 1e-6)
    # continuous slope: flat at both ends of the zone
    eps = 1e-4
    edges = np.array([dm, dm + eps, di - eps, di])
    edge_values = smooth_lambda(edges, dm, di)
    assert abs(edge_values[1] - edge_values[0]) < 1e-6
    assert abs(edge_values[3] - edge_values[2]) < 1e-6


def test_end_effector_step_length_direction_and_goal():
    rng = np.random.default_rng(6)
    ee = rng.uniform(-10, 10, size=(200, 2))
    goal = ee + rng.normal(size=(200, 2)) * rng.choice([0.01, 0.3, 5.0], size=(200, 1))
    goal[:10] = ee[:10]  # exactly at the goal
    speed = 0.5
    step = end_effector_step(ee, goal, speed)
    assert step.shape == (200, 2)
    assert np.all(np.isfinite(step))
    offset = goal - ee
    distance = np.linalg.norm(offset, axis=1)
    np.testing.assert_allclose(np.linalg.norm(step, axis=1), np.minimum(speed, distance), atol=1e-12)
    np.testing.assert_array_equal(step[:10], 0.0)
    moving = distance > 0
    cosine = np.sum(step[moving] * offset[moving], axis=1) / (
        np.linalg.norm(step[moving], axis=1) * distance[moving])
    np.testing.assert_allclose(cosine, 1.0, atol=1e-12)
    # a close goal is reached in exactly one step
    close = distance < speed
    np.testing.assert_allclose(ee[close] + step[close], goal[close], atol=1e-12)


def test_limit_joint_speed_caps_and_keeps_direction():
    rng = np.random.default_rng(7)
    qdot = rng.normal(size=(100, 6)) * rng.choice([0.01, 0.1, 3.0], size=(100, 1))
    qdot[0] = 0.0
    cap = 0.2
    limited = limit_joint_speed(qdot, cap)
    assert np.all(np.isfinite(limited))
    assert np.all(np.max(np.abs(limited), axis=1) <= cap * (1 + 1e-12))
    peak = np.max(np.abs(qdot), axis=1)
    under = peak <= cap
    np.testing.assert_array_equal(limited[under], qdot[under])
    over = ~under
    np.testing.assert_allclose(np.max(np.abs(limited[over]), axis=1), cap, rtol=1e-12)
    # same direction: limited = c * qdot with 0 < c <= 1
    scale = np.sum(limited * qdot, axis=1)[over] / np.sum(qdot * qdot, axis=1)[over]
    np.testing.assert_allclose(limited[over], scale[:, None] * qdot[over], atol=1e-14)
    assert np.all((scale > 0) & (scale <= 1))
    np.testing.assert_array_equal(limit_joint_speed(qdot, np.inf), qdot)


# ----------------------------------------------------------------------------------------------------------
# critical_points
# ----------------------------------------------------------------------------------------------------------


def test_critical_points_segments_match_brute_force():
    rng = np.random.default_rng(8)
    q = rng.uniform(-np.pi, np.pi, size=(20, 6))
    positions = ARM.joint_positions_batch(q)
    centers = rng.uniform(-8, 8, size=(20, 3, 2))
    radii = rng.uniform(0.2, 1.0, size=(20, 3))
    active = rng.random((20, 3)) < 0.7
    crit, link_clearances = critical_points(positions, centers, radii, active, "segments")
    t = np.linspace(0.0, 1.0, 2001)
    for i in range(20):
        pos = positions[i]
        dense = pos[:-1, None, :] + t[None, :, None] * (pos[1:] - pos[:-1])[:, None, :]  # (n, T, 2)
        for k in range(3):
            if not active[i, k]:
                assert crit.clearance[i, k] == np.inf
                assert np.all(link_clearances[i, :, k] == np.inf)
                continue
            gaps = np.linalg.norm(dense - centers[i, k], axis=-1) - radii[i, k]
            np.testing.assert_allclose(link_clearances[i, :, k], gaps.min(axis=1), atol=1e-5)
            assert crit.clearance[i, k] == pytest.approx(link_clearances[i, :, k].min(), abs=1e-12)
            s, point = closest_on_segment(pos[crit.link[i, k]], pos[crit.link[i, k] + 1], centers[i, k])
            np.testing.assert_allclose(crit.point[i, k], point, atol=1e-12)
            assert crit.s[i, k] == pytest.approx(s, abs=1e-12)
            away = point - centers[i, k]
            np.testing.assert_allclose(crit.normal[i, k], away / np.linalg.norm(away), atol=1e-12)


def test_critical_points_joints_and_midpoints_pick_closest_checked_point():
    rng = np.random.default_rng(9)
    q = rng.uniform(-np.pi, np.pi, size=(30, 6))
    positions = ARM.joint_positions_batch(q)
    centers = rng.uniform(-8, 8, size=(30, 1, 2))
    radii = np.full((30, 1), 0.5)
    crit, _ = critical_points(positions, centers, radii, np.ones((30, 1), bool), "joints_and_midpoints")
    for i in range(30):
        pos = positions[i]
        candidates = np.concatenate((pos, 0.5 * (pos[1:] + pos[:-1])))
        gaps = np.linalg.norm(candidates - centers[i, 0], axis=1)
        assert crit.clearance[i, 0] == pytest.approx(gaps.min() - 0.5, abs=1e-12)
        np.testing.assert_allclose(crit.point[i, 0], candidates[np.argmin(gaps)], atol=1e-12)


# ----------------------------------------------------------------------------------------------------------
# The controller: far obstacles, the report's equations
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("damping", [0.0, 0.05, 0.3])
def test_no_obstacle_near_gives_damped_pinv_solution(damping):
    rng = np.random.default_rng(11)
    ctl = NullSpaceController(ARM, unbounded(damping=damping))
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        goal = rng.uniform(-9, 9, 2)
        ee = ARM.joint_positions(q)[-1]
        offset = goal - ee
        step = offset * min(1.0, 0.5 / np.linalg.norm(offset))
        jac = ARM.jacobian(q)  # GTSAM reference
        expected = np.linalg.pinv(jac) @ step if damping == 0 else dls_reference(jac, damping) @ step
        qdot = ctl.joint_velocity(q, goal, FAR, [0.5])
        np.testing.assert_allclose(qdot, expected, atol=1e-12)
        # the end-effector moves along the step, up to the damping error
        sigma_min = np.linalg.svd(jac, compute_uv=False)[-1]
        bound = damping**2 / (sigma_min**2 + damping**2) * np.linalg.norm(step)
        assert np.linalg.norm(jac @ qdot - step) <= bound + 1e-12
        # minimum norm: no component in the null space of J_e (no null-space drift)
        null = np.eye(6) - np.linalg.pinv(jac) @ jac
        np.testing.assert_allclose(null @ qdot, 0.0, atol=1e-12)
        out = ctl(q, goal, FAR, np.array([0.5]))
        assert out.critical_obstacle[0] == -1 and out.critical_link[0] == -1 and out.lam[0] == 0.0
        np.testing.assert_array_equal(out.avoid_direction[0], 0.0)
        np.testing.assert_allclose(out.critical_point[0], ee, atol=1e-12)


def test_no_obstacle_near_with_speed_limit_is_scaled_pinv_solution():
    rng = np.random.default_rng(12)
    cfg = ControllerConfig()
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 6)
        goal = rng.uniform(-9, 9, 2)
        free = NullSpaceController(ARM, cfg.with_(max_joint_speed=np.inf)).joint_velocity(q, goal, FAR, [0.5])
        limited = NullSpaceController(ARM, cfg).joint_velocity(q, goal, FAR, [0.5])
        np.testing.assert_allclose(limited, free * min(1.0, cfg.max_joint_speed / np.abs(free).max()), atol=1e-14)


def test_zero_obstacles_supported():
    ctl = NullSpaceController(ARM, unbounded())
    goal = np.array([2.5, -7.5])
    out = ctl(Q_REPORT, goal, np.zeros((0, 2)), np.zeros(0))
    expected = ctl.joint_velocity(Q_REPORT, goal, FAR, [0.5])
    np.testing.assert_allclose(out.joint_velocity[0], expected, atol=1e-14)
    assert out.critical_obstacle[0] == -1 and out.link_clearances.shape == (1, 6, 0)


def report_reference(q: np.ndarray, goal: np.ndarray, center: np.ndarray, alpha: float, priority: str) -> np.ndarray:
    """The report's eqs. 8 / 6 with exact pseudo-inverses, the closest joint-or-midpoint and a 0.2 step."""
    pos = ARM.joint_positions(q)
    candidates = [(k, 0.0) for k in range(6)] + [(5, 1.0)] + [(k, 0.5) for k in range(6)]
    points = np.array([pos[k] + s * (pos[k + 1] - pos[k]) for k, s in candidates])
    best = int(np.argmin(np.linalg.norm(points - center, axis=1)))
    link, s = candidates[best]
    away = points[best] - center
    x_a = 0.2 * away / np.linalg.norm(away)
    j_a = ARM.point_jacobian(q, link, s)
    j_e = ARM.jacobian(q)
    offset = goal - pos[-1]
    x_e = offset * min(1.0, 0.5 / np.linalg.norm(offset))
    j_a_pinv, j_e_pinv = np.linalg.pinv(j_a), np.linalg.pinv(j_e)
    if priority == "avoid_first":  # eq. 8
        return j_a_pinv @ x_a + (np.eye(6) - alpha * j_a_pinv @ j_a) @ j_e_pinv @ x_e
    return j_e_pinv @ x_e + (np.eye(6) - j_e_pinv @ j_e) @ j_a_pinv @ x_a  # eq. 6


@pytest.mark.parametrize("alpha", [0.05, 0.5, 1.0, 1.5, 3.0])
def test_report_config_implements_equation_8(alpha):
    rng = np.random.default_rng(13)
    ctl = NullSpaceController(ARM, ControllerConfig.report(alpha))
    checked = 0
    for _ in range(40):
        q = rng.uniform(-np.pi, np.pi, 6)
        pos = ARM.joint_positions(q)
        # obstacle 0.6 .. 1.1 from a random joint or midpoint: within the 1.2 trigger of some checked point
        anchor = pos[rng.integers(0, 7)]
        angle = rng.uniform(-np.pi, np.pi)
        center = anchor + rng.uniform(0.6, 1.1) * np.array([np.cos(angle), np.sin(angle)])
        goal = rng.uniform(-9, 9, 2)
        qdot = ctl.joint_velocity(q, goal, center[None], [0.5])
        np.testing.assert_allclose(qdot, report_reference(q, goal, center, alpha, "avoid_first"), atol=1e-9)
        checked += 1
    assert checked == 40


def test_report_ee_first_implements_equation_6():
    rng = np.random.default_rng(14)
    ctl = NullSpaceController(ARM, ControllerConfig.report(1.0).with_(priority="ee_first"))
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        pos = ARM.joint_positions(q)
        center = pos[rng.integers(0, 7)] + np.array([0.5, -0.4])
        goal = rng.uniform(-9, 9, 2)
        qdot = ctl.joint_velocity(q, goal, center[None], [0.5])
        np.testing.assert_allclose(qdot, report_reference(q, goal, center, 1.0, "ee_first"), atol=1e-9)


def test_report_config_alpha_one_moves_critical_point_at_exactly_the_avoid_step():
    # With lambda = 1, eq. 8 is eq. 7: J_A qdot = x_A exactly (full-rank 2-row J_A).
    q = Q_REPORT
    pos = ARM.joint_positions(q)
    mid = 0.5 * (pos[2] + pos[3])
    direction = (pos[3] - pos[2]) / np.linalg.norm(pos[3] - pos[2])
    center = mid + 0.8 * np.array([direction[1], -direction[0]])  # 0.8 from the midpoint, 1.28 from the joints
    out = NullSpaceController(ARM, ControllerConfig.report(1.0))(q, np.array([2.5, -7.5]), center[None],
                                                                  np.array([0.5]))
    np.testing.assert_allclose(out.critical_point[0], mid, atol=1e-12)
    j_a = ARM.point_jacobian(q, 2, 0.5)
    away = (mid - center) / np.linalg.norm(mid - center)
    np.testing.assert_allclose(j_a @ out.joint_velocity[0], 0.2 * away, atol=1e-10)


def test_report_config_trigger_is_1_2_from_the_centre():
    q = Q_REPORT
    pos = ARM.joint_positions(q)
    direction = np.array([1.0, 0.0])  # from the base, away from the arm (which leans to -x)
    ctl = NullSpaceController(ARM, ControllerConfig.report(1.0))
    goal = np.array([2.5, -7.5])
    inside = ctl(q, goal, (pos[0] + 1.19 * direction)[None], np.array([0.5]))
    outside = ctl(q, goal, (pos[0] + 1.21 * direction)[None], np.array([0.5]))
    assert inside.lam[0] == 1.0 and inside.critical_link[0] == 0
    assert outside.lam[0] == 0.0 and outside.critical_obstacle[0] == -1


# ----------------------------------------------------------------------------------------------------------
# The controller: avoidance, continuity, singular cases
# ----------------------------------------------------------------------------------------------------------

AVOID_FIRST_CONFIGS = [
    ControllerConfig(),
    ControllerConfig(avoid_task="full"),
    ControllerConfig(ee_in_null_space="optimal"),
    ControllerConfig(avoid_task="full", ee_in_null_space="optimal"),
    ControllerConfig(unilateral=False),
    ControllerConfig(unilateral=False, avoid_task="full"),
    ControllerConfig(avoid_speed_mode="constant"),
    ControllerConfig(lambda_mode="constant", alpha=1.0),
    ControllerConfig(damping=0.0),
]


@pytest.mark.parametrize("cfg", AVOID_FIRST_CONFIGS, ids=lambda c: f"{c.avoid_task}-{c.ee_in_null_space}-"
                         f"uni{c.unilateral}-{c.avoid_speed_mode}-{c.lambda_mode}-mu{c.damping}")
def test_avoid_first_increases_clearance_inside_safety_distance(cfg):
    rng = np.random.default_rng(15)
    ctl = NullSpaceController(ARM, cfg)
    for _ in range(40):
        q, center, link, s, normal, clearance = obstacle_near_link(rng, (0.02, cfg.safety_distance - 0.02))
        goal = rng.uniform(-9, 9, 2)
        out = ctl(q, goal, center[None], np.array([0.5]))
        qdot = out.joint_velocity[0]
        assert out.critical_link[0] == link
        np.testing.assert_allclose(out.avoid_direction[0], normal, atol=1e-9)
        rate = normal @ ARM.point_jacobian(q, link, s) @ qdot
        assert rate > 0, (q, center, goal)
        before = min_clearance(q, center[None], np.array([0.5]))
        assert before == pytest.approx(clearance, abs=1e-9)
        after = min_clearance(q + 0.01 * qdot, center[None], np.array([0.5]))
        assert after > before


@pytest.mark.parametrize("damping", [0.0, 0.05])
def test_ee_first_increases_clearance_when_the_end_effector_holds_still(damping):
    # eq. 6: avoidance lives in the null space of J_e; with no end-effector motion it still pushes away.
    # Only for the 1-D normal task: a N_e a^T >= 0. With the 2-D task, n^T J_A N_e J_A^+ n can be negative
    # (eq. 6 uses J_A^+, not (J_A N_e)^+), so the report's formulation may push the point the wrong way.
    avoid_task = "normal"
    rng = np.random.default_rng(16)
    ctl = NullSpaceController(ARM, ControllerConfig(priority="ee_first", avoid_task=avoid_task, damping=damping))
    for _ in range(30):
        q, center, link, s, normal, _ = obstacle_near_link(rng, (0.05, 0.35))
        goal = ARM.joint_positions(q)[-1]
        qdot = ctl.joint_velocity(q, goal, center[None], [0.5])
        # the end-effector stays (exactly for exact pseudo-inverses, to the damping leak otherwise)
        assert np.linalg.norm(ARM.jacobian(q) @ qdot) <= (1e-9 if damping == 0 else 1e-4)
        assert normal @ ARM.point_jacobian(q, link, s) @ qdot >= -1e-12
        after = min_clearance(q + 0.01 * qdot, center[None], np.array([0.5]))
        assert after >= min_clearance(q, center[None], np.array([0.5])) - 1e-12


def test_ee_first_drives_end_effector_into_obstacle_on_its_path_but_avoid_first_does_not():
    # The report's finding (section 2.1): with the end-effector task first, an obstacle on its path is hit.
    q = Q_REPORT
    ee = ARM.joint_positions(q)[-1]
    goal = np.array([2.5, -7.5])
    heading = (goal - ee) / np.linalg.norm(goal - ee)
    center = ee + 0.75 * heading  # clearance 0.25 at the end-effector, straight ahead
    rates = {}
    for priority in ("ee_first", "avoid_first"):
        ctl = NullSpaceController(ARM, ControllerConfig(priority=priority))
        out = ctl(q, goal, center[None], np.array([0.5]))
        link = int(out.critical_link[0])
        pos = ARM.joint_positions(q)
        s, _ = closest_on_segment(pos[link], pos[link + 1], center)
        rates[priority] = out.avoid_direction[0] @ ARM.point_jacobian(q, link, s) @ out.joint_velocity[0]
    assert rates["ee_first"] < 0 < rates["avoid_first"]


def test_unilateral_default_leaves_command_unchanged_when_ee_motion_already_clears():
    # module doc: where the end-effector motion alone moves the critical point away at v or faster, the
    # constraint changes nothing (default: avoid_first, projected).
    rng = np.random.default_rng(17)
    ctl = NullSpaceController(ARM, unbounded())
    cases = 0
    while cases < 20:
        q, center, link, s, normal, clearance = obstacle_near_link(rng, (0.5, 1.4))
        goal = rng.uniform(-9, 9, 2)
        free = ctl.joint_velocity(q, goal, FAR, [0.5])
        u = normal @ ARM.point_jacobian(q, link, s) @ free
        if u < 0:  # the arm approaches: the speed allowed there is what matters, skip
            continue
        cases += 1
        out = ctl(q, goal, center[None], np.array([0.5]))
        assert out.lam[0] > 0
        np.testing.assert_allclose(out.joint_velocity[0], free, atol=1e-12)


def test_unilateral_ee_first_leaves_command_unchanged_when_ee_motion_already_clears():
    rng = np.random.default_rng(17)
    ctl = NullSpaceController(ARM, unbounded(priority="ee_first"))
    cases = 0
    while cases < 20:
        q, center, link, s, normal, _ = obstacle_near_link(rng, (0.5, 1.4))
        goal = rng.uniform(-9, 9, 2)
        free = ctl.joint_velocity(q, goal, FAR, [0.5])
        if normal @ ARM.point_jacobian(q, link, s) @ free < 0:
            continue
        cases += 1
        np.testing.assert_allclose(ctl.joint_velocity(q, goal, center[None], [0.5]), free, atol=1e-6)


def test_non_unilateral_never_pulls_a_resting_arm_toward_the_obstacle():
    q = Q_REPORT
    pos = ARM.joint_positions(q)
    direction = pos[3] - pos[2]
    normal = np.array([-direction[1], direction[0]]) / np.linalg.norm(direction)
    ctl = NullSpaceController(ARM, ControllerConfig(unilateral=False))
    goal = pos[-1]  # the end-effector task asks for nothing
    for clearance in (1.2, 0.9, 0.6):
        center = 0.5 * (pos[2] + pos[3]) - normal * (0.5 + clearance)
        qdot = ctl.joint_velocity(q, goal, center[None], [0.5])
        assert min_clearance(q + qdot, center[None], np.array([0.5])) >= clearance - 1e-9


def test_avoid_gain_sets_the_push_out_speed_in_proximity_mode():
    # In proximity mode the speed is the velocity damper min(avoid_gain (d_m - d), max_avoid_speed);
    # avoid_speed is the constant mode's step.
    rng = np.random.default_rng(18)
    q, center, link, s, normal, _ = obstacle_near_link(rng, (0.1, 0.3))
    goal = rng.uniform(-9, 9, 2)
    slow = NullSpaceController(ARM, unbounded(avoid_gain=0.1)).joint_velocity(q, goal, center[None], [0.5])
    fast = NullSpaceController(ARM, unbounded(avoid_gain=1.0)).joint_velocity(q, goal, center[None], [0.5])
    jac = ARM.point_jacobian(q, link, s)
    assert normal @ jac @ fast > normal @ jac @ slow + 1e-6


def approach_path(q: np.ndarray, link: int, side: float, start: float, stop: float, samples: int) -> np.ndarray:
    """Centres moving along the normal of a link midpoint from ``start`` to ``stop`` (centre-to-link distance)."""
    pos = ARM.joint_positions(q)
    direction = pos[link + 1] - pos[link]
    normal = side * np.array([-direction[1], direction[0]]) / np.linalg.norm(direction)
    mid = 0.5 * (pos[link] + pos[link + 1])
    distance = np.linspace(start, stop, samples)
    return mid[None] + distance[:, None] * normal[None]


def max_command_jump(cfg: ControllerConfig, q: np.ndarray, goal: np.ndarray, centers: np.ndarray) -> float:
    n = centers.shape[0]
    out = NullSpaceController(ARM, cfg)(np.repeat(q[None], n, 0), np.repeat(goal[None], n, 0), centers[:, None, :],
                                        np.full((n, 1), 0.5))
    assert np.all(np.isfinite(out.joint_velocity))
    return float(np.max(np.abs(np.diff(out.joint_velocity, axis=0))))


@pytest.mark.parametrize("link,side", [(2, 1.0), (4, -1.0), (1, -1.0)])
def test_command_is_continuous_as_obstacle_enters_influence_zone(link, side):
    # 20001 positions from clearance 2.5 (outside d_i = 1.5) to 0.05 (inside d_m = 0.4): steps of 1.2e-4.
    goal = np.array([2.5, -7.5])
    centers = approach_path(Q_REPORT, link, side, 3.0, 0.55, 20001)
    jump = max_command_jump(ControllerConfig(), Q_REPORT, goal, centers)
    assert jump < 1e-3


def test_continuity_check_detects_the_reports_constant_lambda_switch():
    # positive control of the measure above: the report's on/off trigger is a jump
    goal = np.array([2.5, -7.5])
    centers = approach_path(Q_REPORT, 2, 1.0, 3.0, 0.55, 20001)
    assert max_command_jump(ControllerConfig.report(1.0), Q_REPORT, goal, centers) > 1e-2


SINGULAR_CONFIGS = [ControllerConfig(), ControllerConfig(avoid_task="full"), ControllerConfig(priority="ee_first"),
                    ControllerConfig(ee_in_null_space="optimal"), ControllerConfig(damping=0.0),
                    ControllerConfig.report(1.0)]


@pytest.mark.parametrize("cfg", SINGULAR_CONFIGS, ids=range(len(SINGULAR_CONFIGS)))
@pytest.mark.parametrize("goal", [(0.0, 20.0), (0.0, 12.0), (0.0, 11.9), (0.3, 11.0)])
@pytest.mark.parametrize("center", [(20.0, 20.0), (0.0, 5.0), (0.7, 7.0), (0.0, 12.5)])
def test_stretched_arm_is_finite_and_speed_limited(cfg, goal, center):
    q = np.zeros(6)  # fully stretched along +y: J_e has rank 1
    out = NullSpaceController(ARM, cfg)(q, np.array(goal), np.array([center]), np.array([0.5]))
    qdot = out.joint_velocity[0]
    assert np.all(np.isfinite(qdot))
    if np.isfinite(cfg.max_joint_speed):
        assert np.max(np.abs(qdot)) <= cfg.max_joint_speed * (1 + 1e-12)
    else:
        assert np.max(np.abs(qdot)) < 10.0
    if goal == (0.0, 12.0) and center == (20.0, 20.0):
        np.testing.assert_allclose(qdot, 0.0, atol=1e-12)  # at the goal, nothing near
    for field in out:
        assert np.all(np.isfinite(field[np.isfinite(field)]))
    assert np.all(np.isfinite(out.critical_point))


def on_arm_centres() -> dict[str, np.ndarray]:
    pos = ARM.joint_positions(Q_REPORT)
    return {
        "base": pos[0],
        "joint2": pos[2],
        "end_effector": pos[6],
        "link3_mid": 0.5 * (pos[3] + pos[4]),
        "link1_0.7": pos[1] + 0.7 * (pos[2] - pos[1]),
    }


@pytest.mark.parametrize("cfg", SINGULAR_CONFIGS, ids=range(len(SINGULAR_CONFIGS)))
@pytest.mark.parametrize("where", list(on_arm_centres()))
def test_obstacle_centre_on_the_arm_gives_defined_output(cfg, where):
    center = on_arm_centres()[where]
    out = NullSpaceController(ARM, cfg)(Q_REPORT, np.array([2.5, -7.5]), center[None], np.array([0.5]))
    assert np.all(np.isfinite(out.joint_velocity))
    if np.isfinite(cfg.max_joint_speed):
        assert np.max(np.abs(out.joint_velocity)) <= cfg.max_joint_speed * (1 + 1e-12)
    assert out.critical_obstacle[0] == 0 and 0 <= out.critical_link[0] < 6
    assert np.linalg.norm(out.avoid_direction[0]) == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.isfinite(out.critical_point))
    assert out.lam[0] > 0
    if cfg.checked_points == "segments":
        np.testing.assert_allclose(out.critical_point[0], center, atol=1e-12)
        # the fallback normal is perpendicular to the critical link
        pos = ARM.joint_positions(Q_REPORT)
        link = out.critical_link[0]
        assert abs(np.dot(out.avoid_direction[0], pos[link + 1] - pos[link])) < 1e-12


# ----------------------------------------------------------------------------------------------------------
# Several obstacles, batching
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("cfg", [ControllerConfig(), ControllerConfig(avoid_task="full"), ControllerConfig.report(1.5),
                                 ControllerConfig(priority="ee_first", ee_in_null_space="optimal")],
                         ids=range(4))
def test_inactive_obstacles_are_ignored(cfg):
    rng = np.random.default_rng(19)
    n = 30
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    goal = rng.uniform(-9, 9, (n, 2))
    positions = ARM.joint_positions_batch(q)
    centers = rng.uniform(-9, 9, (n, 3, 2))
    centers[:, 1] = positions[:, 3] + 0.3  # inactive obstacles right on the arm
    centers[:, 2] = positions[:, 5] - 0.2
    radii = np.full((n, 3), 0.5)
    velocities = rng.uniform(-0.1, 0.1, (n, 3, 2))
    ctl = NullSpaceController(ARM, cfg)
    active = np.zeros((n, 3), bool)
    active[:, 0] = True
    masked = ctl(q, goal, centers, radii, velocities, active)
    alone = ctl(q, goal, centers[:, :1], radii[:, :1], velocities[:, :1])
    np.testing.assert_allclose(masked.joint_velocity, alone.joint_velocity, atol=1e-12)
    np.testing.assert_array_equal(masked.lam, alone.lam)
    np.testing.assert_array_equal(masked.critical_obstacle, alone.critical_obstacle)
    np.testing.assert_allclose(masked.critical_point, alone.critical_point, atol=1e-12)
    assert np.all(masked.link_clearances[:, :, 1:] == np.inf)
    # all inactive: the obstacle-free command
    none = ctl(q, goal, centers, radii, velocities, np.zeros((n, 3), bool))
    free = ctl(q, goal, np.full((n, 1, 2), 50.0), np.full((n, 1), 0.5))
    np.testing.assert_allclose(none.joint_velocity, free.joint_velocity, atol=1e-12)
    assert np.all(none.critical_obstacle == -1)


def test_several_active_obstacles_push_every_near_point_away():
    # two obstacles inside d_m at two links: the default controller increases both clearances
    q = Q_REPORT
    pos = ARM.joint_positions(q)
    centers = []
    for link in (1, 4):
        direction = pos[link + 1] - pos[link]
        normal = np.array([-direction[1], direction[0]]) / np.linalg.norm(direction)
        centers.append(0.5 * (pos[link] + pos[link + 1]) + normal * (0.5 + 0.2))
    centers = np.array(centers)
    radii = np.array([0.5, 0.5])
    out = NullSpaceController(ARM)(q, np.array([2.5, -7.5]), centers, radii)
    qdot = out.joint_velocity[0]
    assert np.all(np.isfinite(qdot))
    before = ARM.clearances(q, centers, radii).min(axis=0)
    after = ARM.clearances(q + 0.01 * qdot, centers, radii).min(axis=0)
    assert np.all(after > before)


@pytest.mark.parametrize("cfg", [ControllerConfig(), ControllerConfig(avoid_task="full"), ControllerConfig.report(1.0),
                                 ControllerConfig(priority="ee_first"), ControllerConfig(ee_in_null_space="optimal")],
                         ids=range(5))
def test_batched_call_equals_single_calls(cfg):
    rng = np.random.default_rng(20)
    n = 40
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    goal = rng.uniform(-9, 9, (n, 2))
    centers = rng.uniform(-6, 6, (n, 3, 2))
    radii = rng.uniform(0.3, 1.0, (n, 3))
    velocities = rng.uniform(-0.1, 0.1, (n, 3, 2))
    ctl = NullSpaceController(ARM, cfg)
    out = ctl(q, goal, centers, radii, velocities)
    near = out.critical_obstacle >= 0
    assert 0 < near.sum() < n  # a mixed batch: both branches are exercised
    single = np.array([ctl.joint_velocity(q[i], goal[i], centers[i], radii[i], velocities[i]) for i in range(n)])
    np.testing.assert_allclose(out.joint_velocity, single, atol=1e-12, rtol=0)
    one = ctl(q[3], goal[3], centers[3], radii[3], velocities[3])  # unbatched arrays keep a batch of one
    assert one.joint_velocity.shape == (1, 6)
    np.testing.assert_allclose(one.joint_velocity[0], single[3], atol=1e-12)


# ----------------------------------------------------------------------------------------------------------
# ControllerConfig
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["priority", "avoid_task", "lambda_mode", "avoid_speed_mode", "checked_points",
                                  "ee_in_null_space"])
def test_config_rejects_bad_choice(name):
    with pytest.raises(ValueError, match=f"^{name} "):
        ControllerConfig(**{name: "nonsense"})


@pytest.mark.parametrize("name", ["alpha", "avoid_speed", "avoid_gain", "max_avoid_speed", "ee_speed", "damping",
                                  "safety_distance"])
@pytest.mark.parametrize("value", [-0.1, np.nan, np.inf])
def test_config_rejects_negative_or_non_finite(name, value):
    with pytest.raises(ValueError, match=f"^{name} "):
        ControllerConfig(**{name: value})


@pytest.mark.parametrize("influence", [0.4, 0.3, -1.0, np.inf, np.nan])
def test_config_influence_must_exceed_safety(influence):
    with pytest.raises(ValueError, match="^influence_distance "):
        ControllerConfig(safety_distance=0.4, influence_distance=influence)


@pytest.mark.parametrize("value", [0.0, -1.0, np.nan])
def test_config_max_joint_speed_positive(value):
    with pytest.raises(ValueError, match="^max_joint_speed "):
        ControllerConfig(max_joint_speed=value)


def test_config_accepts_boundaries_and_with_validates():
    ControllerConfig(damping=0.0, alpha=0.0, max_joint_speed=np.inf, safety_distance=0.0, influence_distance=1e-9)
    cfg = ControllerConfig()
    changed = cfg.with_(damping=0.1, priority="ee_first")
    assert changed.damping == 0.1 and changed.priority == "ee_first" and cfg.damping == 0.05
    with pytest.raises(ValueError, match="bogus"):
        cfg.with_(bogus=1.0)
    with pytest.raises(ValueError, match="^damping "):
        cfg.with_(damping=-1.0)
    with pytest.raises(ValueError, match="^influence_distance "):
        cfg.with_(safety_distance=2.0)


@pytest.mark.parametrize("alpha", [0.05, 1.0, 3.0])
def test_report_config_settings(alpha):
    cfg = ControllerConfig.report(alpha)
    assert cfg.priority == "avoid_first" and cfg.avoid_task == "full"
    assert cfg.lambda_mode == "constant" and cfg.alpha == alpha
    assert cfg.avoid_speed_mode == "constant" and cfg.avoid_speed == 0.2
    assert cfg.checked_points == "joints_and_midpoints"
    assert cfg.damping == 0.0 and cfg.max_joint_speed == np.inf
    assert not cfg.unilateral and not cfg.obstacle_feedforward
    assert cfg.ee_speed == 0.5 and cfg.ee_in_null_space == "projected"
    # triggered at 1.2 from the centre of a disc of radius 0.5: clearance 0.7
    assert cfg.influence_distance == pytest.approx(0.7) and cfg.safety_distance == 0.0
    assert ControllerConfig.report(alpha, trigger_distance=2.0, obstacle_radius=1.0).influence_distance == 1.0


def documented_defaults(cls: type) -> dict[str, object]:
    table = {}
    for line in (cls.__doc__ or "").splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]  # the meaning may hold "|"
        if len(cells) >= 3 and cells[0].startswith("``"):
            table[cells[0].strip("`")] = ast.literal_eval(cells[-1].strip("`"))
    return table


def test_controller_config_documented_defaults_match():
    table = documented_defaults(ControllerConfig)
    actual = {f.name: f.default for f in fields(ControllerConfig) if f.default is not MISSING}
    assert set(table) == set(actual)
    assert {name: actual[name] for name in table} == table


def test_controller_config_documented_choices_match():
    # the parts of the table that do agree: every documented default is a valid value of its field
    table = documented_defaults(ControllerConfig)
    assert len(table) >= 15
    ControllerConfig(**table)
