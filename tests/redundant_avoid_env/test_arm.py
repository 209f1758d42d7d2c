"""Tests of ``redundant_avoid_env.arm``: GTSAM reference vs hand-computed values, the batched numpy kernels,
finite differences and brute-force clearances."""

from __future__ import annotations

import math

import gtsam
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from redundant_avoid_env.arm import (
    BASE_ANGLE,
    PlanarArm,
    clearances_batch,
    end_effector_jacobian_from_positions,
    joint_positions_batch,
    link_angles_batch,
    point_jacobian_from_positions,
    segment_closest_points,
    validate_circles,
    validate_link_lengths,
)

TOL = 1e-9
FD_STEP = 1e-6
FD_TOL = 1e-6
TWO_PI = 2 * np.pi

HYP = settings(max_examples=60, deadline=None)


# ----------------------------------------------------------------------------------------------------------
# Helpers (independent of the implementation under test where it matters)
# ----------------------------------------------------------------------------------------------------------


def wrap(angle: float) -> float:
    """Wrap to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def angle_diff(a: float, b: float) -> float:
    return wrap(a - b)


def hand_fk(q: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, float]:
    """Plain-python forward kinematics from absolute angles (no numpy cumsum, no GTSAM)."""
    x, y, angle = 0.0, 0.0, math.pi / 2
    for qi, li in zip(q, lengths, strict=True):
        angle += float(qi)
        x += float(li) * math.cos(angle)
        y += float(li) * math.sin(angle)
    return np.array([x, y]), angle


def gtsam_point(arm: PlanarArm, q: np.ndarray, link: int, s: float) -> np.ndarray:
    positions = arm.joint_positions(q)
    return positions[link] + s * (positions[link + 1] - positions[link])


def fd_jacobian(func, q: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    """Central finite differences of a vector function of q: (m, n)."""
    q = np.asarray(q, dtype=np.float64)
    columns = []
    for j in range(q.size):
        dq = np.zeros_like(q)
        dq[j] = h
        columns.append((np.asarray(func(q + dq)) - np.asarray(func(q - dq))) / (2 * h))
    return np.stack(columns, axis=-1)


def fd_orientation_row(arm: PlanarArm, q: np.ndarray, link: int | None = None, h: float = FD_STEP) -> np.ndarray:
    """Central differences of the (wrapped) frame angle of joint ``link`` (default: end-effector)."""
    index = arm.n_joints if link is None else link
    row = np.zeros(q.size)
    for j in range(q.size):
        dq = np.zeros_like(q)
        dq[j] = h
        plus = arm.joint_poses(q + dq)[index].theta()
        minus = arm.joint_poses(q - dq)[index].theta()
        row[j] = angle_diff(plus, minus) / (2 * h)
    return row


def brute_force_segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray, samples: int = 20001) -> float:
    t = np.linspace(0.0, 1.0, samples)[:, None]
    points = a + t * (b - a)
    return float(np.min(np.linalg.norm(points - c, axis=1)))


@st.composite
def arm_and_q(draw, min_links: int = 2, max_links: int = 8):
    n = draw(st.integers(min_links, max_links))
    lengths = draw(st.lists(st.floats(0.1, 5.0), min_size=n, max_size=n))
    q = draw(st.lists(st.floats(-TWO_PI, TWO_PI), min_size=n, max_size=n))
    return PlanarArm(lengths), np.array(q)


@st.composite
def arm_q_link_s(draw):
    arm, q = draw(arm_and_q())
    link = draw(st.integers(0, arm.n_links - 1))
    s = draw(st.floats(0.0, 1.0))
    return arm, q, link, s


def random_arm(rng: np.random.Generator, n: int | None = None) -> PlanarArm:
    n = int(rng.integers(2, 9)) if n is None else n
    return PlanarArm(rng.uniform(0.1, 5.0, size=n))


# ----------------------------------------------------------------------------------------------------------
# Construction and properties
# ----------------------------------------------------------------------------------------------------------


def test_default_arm_is_six_links_of_two():
    arm = PlanarArm()
    assert arm.n_joints == 6
    assert arm.n_links == 6
    np.testing.assert_array_equal(arm.link_lengths, np.full(6, 2.0))
    assert arm.reach == pytest.approx(12.0)
    assert arm.inner_reach == 0.0
    assert "PlanarArm" in repr(arm)


def test_link_lengths_read_only():
    arm = PlanarArm([1.0, 2.0])
    with pytest.raises(ValueError):
        arm.link_lengths[0] = 5.0


def test_inner_reach_with_dominant_link():
    arm = PlanarArm([5.0, 1.0, 1.0])
    assert arm.reach == pytest.approx(7.0)
    assert arm.inner_reach == pytest.approx(3.0)
    # Folding the short links back over the long one reaches exactly the inner reach.
    ee = arm.joint_positions([0.0, np.pi, 0.0])[-1]
    assert np.linalg.norm(ee) == pytest.approx(arm.inner_reach)


def test_base_pose():
    arm = PlanarArm()
    assert arm.base.x() == 0.0 and arm.base.y() == 0.0
    assert arm.base.theta() == pytest.approx(np.pi / 2)
    assert BASE_ANGLE == pytest.approx(np.pi / 2)


# ----------------------------------------------------------------------------------------------------------
# Known values
# ----------------------------------------------------------------------------------------------------------


def test_zero_configuration_points_up():
    arm = PlanarArm()
    pose = arm.fk(np.zeros(6))
    assert isinstance(pose, gtsam.Pose2)
    assert pose.x() == pytest.approx(0.0, abs=1e-12)
    assert pose.y() == pytest.approx(12.0, abs=1e-12)
    assert pose.theta() == pytest.approx(np.pi / 2, abs=1e-12)
    expected = np.array([[0.0, 2.0 * k] for k in range(7)])
    np.testing.assert_allclose(arm.joint_positions(np.zeros(6)), expected, atol=1e-12)


def test_hand_computed_configuration():
    arm = PlanarArm()
    q = np.deg2rad([60.0, 0.0, 0.0, -30.0, 0.0, -30.0])
    # Absolute link angles: 150, 150, 150, 120, 120, 90 degrees, each link 2.0 long.
    # x = 2 (3 cos150 + 2 cos120 + cos90) = 2 (-3 sqrt3 / 2 - 1)      = -3 sqrt3 - 2
    # y = 2 (3 sin150 + 2 sin120 + sin90) = 2 (3 / 2 + sqrt3 + 1)     =  5 + 2 sqrt3
    sqrt3 = math.sqrt(3.0)
    expected_x = -3.0 * sqrt3 - 2.0
    expected_y = 5.0 + 2.0 * sqrt3
    pose = arm.fk(q)
    assert pose.x() == pytest.approx(expected_x, abs=1e-12)
    assert pose.y() == pytest.approx(expected_y, abs=1e-12)
    assert pose.theta() == pytest.approx(np.pi / 2, abs=1e-12)
    # Intermediate joints, also by hand: each 150° link adds (-sqrt3, 1); each 120° link adds (-1, sqrt3).
    expected = np.array(
        [
            [0.0, 0.0],
            [-sqrt3, 1.0],
            [-2 * sqrt3, 2.0],
            [-3 * sqrt3, 3.0],
            [-3 * sqrt3 - 1.0, 3.0 + sqrt3],
            [-3 * sqrt3 - 2.0, 3.0 + 2 * sqrt3],
            [-3 * sqrt3 - 2.0, 5.0 + 2 * sqrt3],
        ]
    )
    np.testing.assert_allclose(arm.joint_positions(q), expected, atol=1e-12)
    np.testing.assert_allclose(arm.joint_positions_batch(q[None])[0], expected, atol=1e-12)


def test_joint_pose_orientations_are_cumulative():
    arm = PlanarArm()
    q = np.deg2rad([60.0, 0.0, 0.0, -30.0, 0.0, -30.0])
    expected_deg = [150, 150, 150, 120, 120, 90, 90]
    for pose, deg in zip(arm.joint_poses(q), expected_deg, strict=True):
        assert angle_diff(pose.theta(), math.radians(deg)) == pytest.approx(0.0, abs=1e-12)


def test_folded_configuration_known_values():
    arm = PlanarArm()
    # Second link folds straight back: joints go up to y=2, then down along -y.
    q = np.array([0.0, np.pi, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(arm.fk(q).translation(), [0.0, -8.0], atol=1e-12)
    # Zig-zag: every link folds back; the end-effector returns to the base.
    q = np.array([0.0, np.pi, np.pi, np.pi, np.pi, np.pi])
    positions = arm.joint_positions(q)
    np.testing.assert_allclose(positions[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(positions[:, 1], [0, 2, 0, 2, 0, 2, 0], atol=1e-12)


@HYP
@given(arm_and_q())
def test_fk_matches_hand_fk_and_orientation_is_wrapped_sum(arm_q):
    arm, q = arm_q
    pose = arm.fk(q)
    position, angle = hand_fk(q, arm.link_lengths)
    np.testing.assert_allclose([pose.x(), pose.y()], position, atol=TOL)
    assert -np.pi - 1e-12 <= pose.theta() <= np.pi + 1e-12
    assert angle_diff(pose.theta(), np.pi / 2 + np.sum(q)) == pytest.approx(0.0, abs=TOL)
    assert angle_diff(pose.theta(), angle) == pytest.approx(0.0, abs=TOL)


@HYP
@given(arm_and_q())
def test_joint_positions_base_first_and_link_lengths_preserved(arm_q):
    arm, q = arm_q
    positions = arm.joint_positions(q)
    assert positions.shape == (arm.n_joints + 1, 2)
    np.testing.assert_allclose(positions[0], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(positions[-1], arm.fk(q).translation(), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(np.diff(positions, axis=0), axis=1), arm.link_lengths, atol=TOL)
    assert np.linalg.norm(positions[-1]) <= arm.reach + TOL
    assert np.linalg.norm(positions[-1]) >= arm.inner_reach - TOL


def test_fk_is_periodic_in_q():
    arm = PlanarArm([1.0, 2.0, 3.0])
    q = np.array([0.3, -1.2, 2.0])
    shift = np.array([TWO_PI, -TWO_PI, 2 * TWO_PI])
    np.testing.assert_allclose(arm.joint_positions(q + shift), arm.joint_positions(q), atol=1e-12)


# ----------------------------------------------------------------------------------------------------------
# GTSAM reference vs batched numpy kernels
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(5))
def test_batch_positions_and_jacobians_match_gtsam_random(seed):
    rng = np.random.default_rng(seed)
    arm = random_arm(rng)
    n = arm.n_joints
    batch = 40
    q = rng.uniform(-TWO_PI, TWO_PI, size=(batch, n))
    positions = arm.joint_positions_batch(q)
    jac = arm.jacobian_batch(q)
    links = rng.integers(0, n, size=batch)
    s = rng.uniform(0.0, 1.0, size=batch)
    point_jac = arm.point_jacobian_batch(q, links, s)
    assert positions.shape == (batch, n + 1, 2)
    assert jac.shape == (batch, 2, n)
    assert point_jac.shape == (batch, 2, n)
    np.testing.assert_allclose(joint_positions_batch(q, arm.link_lengths), positions, atol=0)
    np.testing.assert_allclose(end_effector_jacobian_from_positions(positions), jac, atol=0)
    for i in range(batch):
        np.testing.assert_allclose(positions[i], arm.joint_positions(q[i]), atol=TOL)
        np.testing.assert_allclose(jac[i], arm.jacobian(q[i]), atol=TOL)
        np.testing.assert_allclose(point_jac[i], arm.point_jacobian(q[i], int(links[i]), float(s[i])), atol=TOL)


def test_link_angles_batch():
    q = np.array([[0.1, 0.2, -0.3], [1.0, 1.0, 1.0]])
    np.testing.assert_allclose(
        link_angles_batch(q), np.pi / 2 + np.array([[0.1, 0.3, 0.0], [1.0, 2.0, 3.0]]), atol=1e-15
    )


@HYP
@given(arm_and_q())
def test_hypothesis_positions_and_ee_jacobian_match_gtsam(arm_q):
    arm, q = arm_q
    positions = arm.joint_positions_batch(q[None])
    np.testing.assert_allclose(positions[0], arm.joint_positions(q), atol=TOL)
    np.testing.assert_allclose(arm.jacobian_batch(q[None])[0], arm.jacobian(q), atol=TOL)
    np.testing.assert_allclose(end_effector_jacobian_from_positions(positions)[0], arm.jacobian(q), atol=TOL)


@HYP
@given(arm_q_link_s())
def test_hypothesis_point_jacobian_matches_gtsam(case):
    arm, q, link, s = case
    reference = arm.point_jacobian(q, link, s)
    batched = arm.point_jacobian_batch(q[None], link, s)[0]
    kernel = point_jacobian_from_positions(
        joint_positions_batch(q[None], arm.link_lengths), np.array([link]), np.array([s])
    )[0]
    np.testing.assert_allclose(batched, reference, atol=TOL)
    np.testing.assert_allclose(kernel, reference, atol=TOL)
    # Joints beyond the link do not move the point.
    np.testing.assert_array_equal(reference[:, link + 1 :], 0.0)
    np.testing.assert_array_equal(batched[:, link + 1 :], 0.0)


@HYP
@given(arm_and_q())
def test_ee_jacobian_is_point_jacobian_at_tip(arm_q):
    arm, q = arm_q
    n = arm.n_links
    np.testing.assert_allclose(arm.jacobian(q), arm.point_jacobian(q, n - 1, 1.0), atol=0)
    np.testing.assert_allclose(
        arm.jacobian(q, orientation=True), arm.point_jacobian(q, n - 1, 1.0, orientation=True), atol=0
    )
    # The start of link k is the end of link k - 1 (joint k's column is zero: the point is on its axis).
    for k in range(1, n):
        np.testing.assert_allclose(arm.point_jacobian(q, k, 0.0), arm.point_jacobian(q, k - 1, 1.0), atol=TOL)
    # The base point never moves.
    np.testing.assert_array_equal(arm.point_jacobian(q, 0, 0.0), 0.0)


def test_point_jacobian_batch_broadcasts_scalars_and_per_row_arrays():
    rng = np.random.default_rng(7)
    arm = PlanarArm()
    q = rng.uniform(-np.pi, np.pi, size=(5, 6))
    scalar = arm.point_jacobian_batch(q, 3, 0.25)
    per_row = arm.point_jacobian_batch(q, np.full(5, 3), np.full(5, 0.25))
    np.testing.assert_array_equal(scalar, per_row)
    for i in range(5):
        np.testing.assert_allclose(scalar[i], arm.point_jacobian(q[i], 3, 0.25), atol=TOL)


def test_point_jacobian_accepts_numpy_integer_link():
    arm = PlanarArm()
    q = np.full(6, 0.2)
    np.testing.assert_array_equal(arm.point_jacobian(q, np.int64(2), 0.5), arm.point_jacobian(q, 2, 0.5))


def test_batch_of_one_dimensional_kernel_input_has_batch_shape():
    arm = PlanarArm([1.0, 1.0, 1.0])
    q = np.zeros((0, 3))
    assert arm.joint_positions_batch(q).shape == (0, 4, 2)
    assert arm.jacobian_batch(q).shape == (0, 2, 3)


# ----------------------------------------------------------------------------------------------------------
# Jacobians vs finite differences of the GTSAM reference
# ----------------------------------------------------------------------------------------------------------


@HYP
@given(arm_and_q())
def test_ee_jacobian_matches_finite_differences(arm_q):
    arm, q = arm_q
    numeric = fd_jacobian(lambda x: arm.fk(x).translation(), q)
    np.testing.assert_allclose(arm.jacobian(q), numeric, atol=FD_TOL)
    np.testing.assert_allclose(arm.jacobian_batch(q[None])[0], numeric, atol=FD_TOL)


@HYP
@given(arm_and_q())
def test_ee_jacobian_with_orientation_matches_finite_differences(arm_q):
    arm, q = arm_q
    jac = arm.jacobian(q, orientation=True)
    assert jac.shape == (3, arm.n_joints)
    numeric_position = fd_jacobian(lambda x: arm.fk(x).translation(), q)
    numeric_theta = fd_orientation_row(arm, q)
    np.testing.assert_allclose(jac[:2], numeric_position, atol=FD_TOL)
    np.testing.assert_allclose(jac[2], numeric_theta, atol=FD_TOL)
    np.testing.assert_allclose(jac[2], 1.0, atol=0)


@HYP
@given(arm_q_link_s())
def test_point_jacobian_matches_finite_differences(case):
    arm, q, link, s = case
    numeric = fd_jacobian(lambda x: gtsam_point(arm, x, link, s), q)
    np.testing.assert_allclose(arm.point_jacobian(q, link, s), numeric, atol=FD_TOL)
    jac3 = arm.point_jacobian(q, link, s, orientation=True)
    assert jac3.shape == (3, arm.n_joints)
    np.testing.assert_allclose(jac3[:2], numeric, atol=FD_TOL)
    np.testing.assert_allclose(jac3[2], fd_orientation_row(arm, q, link), atol=FD_TOL)


@pytest.mark.parametrize("seed", range(3))
def test_batched_point_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(100 + seed)
    arm = random_arm(rng)
    batch = 15
    q = rng.uniform(-TWO_PI, TWO_PI, size=(batch, arm.n_joints))
    links = rng.integers(0, arm.n_links, size=batch)
    s = rng.uniform(0.0, 1.0, size=batch)
    # Endpoints of the s range are included explicitly.
    s[0], s[1] = 0.0, 1.0
    jac = arm.point_jacobian_batch(q, links, s)
    for i in range(batch):
        link, frac = int(links[i]), float(s[i])
        numeric = fd_jacobian(lambda x, link=link, frac=frac: gtsam_point(arm, x, link, frac), q[i])
        np.testing.assert_allclose(jac[i], numeric, atol=FD_TOL)


# ----------------------------------------------------------------------------------------------------------
# Singular and edge configurations
# ----------------------------------------------------------------------------------------------------------


def test_stretched_arm_jacobian_is_rank_one():
    arm = PlanarArm()
    q = np.zeros(6)
    for jac in (arm.jacobian(q), arm.jacobian_batch(q[None])[0]):
        assert np.all(np.isfinite(jac))
        singular = np.linalg.svd(jac, compute_uv=False)
        assert singular[0] > 1.0
        assert singular[1] == pytest.approx(0.0, abs=1e-12)
        assert np.linalg.matrix_rank(jac, tol=1e-9) == 1
        # Every joint moves the tip sideways (-x) by its lever arm: 12, 10, ..., 2.
        np.testing.assert_allclose(jac[0], -np.array([12.0, 10.0, 8.0, 6.0, 4.0, 2.0]), atol=1e-12)
        np.testing.assert_allclose(jac[1], 0.0, atol=1e-12)
    jac3 = arm.jacobian(q, orientation=True)
    singular3 = np.linalg.svd(jac3, compute_uv=False)
    assert np.linalg.matrix_rank(jac3, tol=1e-9) == 2
    assert singular3[2] == pytest.approx(0.0, abs=1e-12)


def test_folded_arm_jacobian_is_finite_and_singular():
    arm = PlanarArm()
    q = np.array([0.0, np.pi, np.pi, np.pi, np.pi, np.pi])  # zig-zag back to the base, all on the y axis
    for jac in (arm.jacobian(q), arm.jacobian_batch(q[None])[0]):
        assert np.all(np.isfinite(jac))
        assert np.linalg.matrix_rank(jac, tol=1e-9) == 1
        numeric = fd_jacobian(lambda x: arm.fk(x).translation(), q)
        np.testing.assert_allclose(jac, numeric, atol=FD_TOL)
    point_jac = arm.point_jacobian_batch(np.tile(q, (6, 1)), np.arange(6), np.full(6, 0.5))
    assert np.all(np.isfinite(point_jac))


def test_generic_configuration_jacobian_has_full_rank():
    arm = PlanarArm()
    q = np.deg2rad([60.0, 0.0, 0.0, -30.0, 0.0, -30.0])
    assert np.linalg.matrix_rank(arm.jacobian(q), tol=1e-9) == 2
    assert np.linalg.matrix_rank(arm.jacobian(q, orientation=True), tol=1e-9) == 3


# ----------------------------------------------------------------------------------------------------------
# Clearances
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_clearances_against_dense_sampling(seed):
    rng = np.random.default_rng(200 + seed)
    arm = random_arm(rng)
    q = rng.uniform(-TWO_PI, TWO_PI, size=arm.n_joints)
    n_circles = 5
    centers = rng.uniform(-arm.reach, arm.reach, size=(n_circles, 2))
    radii = rng.uniform(0.0, 1.0, size=n_circles)
    clearance = arm.clearances(q, centers, radii)
    assert clearance.shape == (arm.n_links, n_circles)
    positions = arm.joint_positions(q)
    samples = 20001
    for k in range(arm.n_links):
        resolution = arm.link_lengths[k] / (samples - 1) / 2
        for j in range(n_circles):
            sampled = brute_force_segment_distance(positions[k], positions[k + 1], centers[j], samples)
            exact = clearance[k, j] + radii[j]
            assert exact <= sampled + 1e-12
            assert sampled - exact <= resolution + 1e-12


@HYP
@given(arm_and_q(max_links=5), st.data())
def test_hypothesis_clearances_against_sampling_and_batch(arm_q, data):
    arm, q = arm_q
    n_circles = data.draw(st.integers(1, 3))
    coord = st.floats(-arm.reach - 1, arm.reach + 1)
    centers = np.array(data.draw(st.lists(st.tuples(coord, coord), min_size=n_circles, max_size=n_circles)))
    radii = np.array(data.draw(st.lists(st.floats(0.0, 2.0), min_size=n_circles, max_size=n_circles)))
    clearance = arm.clearances(q, centers, radii)
    batched = arm.clearances_batch(q[None], centers[None], radii[None])
    assert batched.shape == (1, arm.n_links, n_circles)
    np.testing.assert_allclose(batched[0], clearance, atol=TOL)
    positions = arm.joint_positions(q)
    samples = 2001
    for k in range(arm.n_links):
        resolution = arm.link_lengths[k] / (samples - 1) / 2
        for j in range(n_circles):
            sampled = brute_force_segment_distance(positions[k], positions[k + 1], centers[j], samples)
            assert clearance[k, j] + radii[j] <= sampled + 1e-9
            assert sampled - (clearance[k, j] + radii[j]) <= resolution + 1e-9


def test_segment_closest_points_s_and_point_are_consistent():
    rng = np.random.default_rng(3)
    arm = PlanarArm()
    q = rng.uniform(-np.pi, np.pi, size=(4, 6))
    centers = rng.uniform(-12, 12, size=(4, 3, 2))
    positions = arm.joint_positions_batch(q)
    s, distance = segment_closest_points(positions, centers)
    assert s.shape == (4, 6, 3) and distance.shape == (4, 6, 3)
    assert np.all((s >= 0) & (s <= 1))
    for i in range(4):
        for k in range(6):
            for j in range(3):
                point = positions[i, k] + s[i, k, j] * (positions[i, k + 1] - positions[i, k])
                assert np.linalg.norm(point - centers[i, j]) == pytest.approx(distance[i, k, j], abs=1e-12)


def test_circle_touching_a_joint_has_zero_clearance():
    arm = PlanarArm()
    r = 0.7
    # Elbow: link 0 up to (0, 2), link 1 goes along -x. A circle outside the corner, touching the joint.
    q = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0])
    joint = arm.joint_positions(q)[1]
    np.testing.assert_allclose(joint, [0.0, 2.0], atol=1e-12)
    center = joint + r * np.array([1.0, 1.0]) / math.sqrt(2.0)
    clearance = arm.clearances(q, center[None], [r])
    np.testing.assert_allclose(clearance[:2, 0], 0.0, atol=1e-12)
    assert np.all(clearance[2:, 0] > 0)
    s, _ = segment_closest_points(arm.joint_positions_batch(q[None]), center[None, None])
    assert s[0, 0, 0] == pytest.approx(1.0)
    assert s[0, 1, 0] == pytest.approx(0.0)
    # Straight arm, circle touching joint 2 from the side: links 1 and 2 both touch it.
    q = np.zeros(6)
    clearance = arm.clearances(q, [[r, 4.0]], [r])
    np.testing.assert_allclose(clearance[1:3, 0], 0.0, atol=1e-12)
    # Circle beyond the tip, touching the end-effector.
    clearance = arm.clearances(q, [[0.0, 12.0 + r]], [r])
    assert clearance[5, 0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(clearance[:, 0], [10.0, 8.0, 6.0, 4.0, 2.0, 0.0], atol=1e-12)


def test_circle_centred_on_a_link_gives_minus_radius():
    arm = PlanarArm()
    q = np.deg2rad([60.0, 0.0, 0.0, -30.0, 0.0, -30.0])
    positions = arm.joint_positions(q)
    radii = np.array([0.3, 1.1, 0.0])
    centers = np.array(
        [
            0.5 * (positions[2] + positions[3]),  # midpoint of link 2
            positions[4] + 0.25 * (positions[5] - positions[4]),  # a quarter along link 4
            positions[5],  # the joint between links 4 and 5, radius zero
        ]
    )
    clearance = arm.clearances(q, centers, radii)
    assert clearance[2, 0] == pytest.approx(-0.3, abs=1e-12)
    assert clearance[4, 1] == pytest.approx(-1.1, abs=1e-12)
    assert clearance[4, 2] == pytest.approx(0.0, abs=1e-12)
    assert clearance[5, 2] == pytest.approx(0.0, abs=1e-12)
    batched = arm.clearances_batch(q[None], centers[None], radii[None])[0]
    np.testing.assert_allclose(batched, clearance, atol=TOL)


def test_stretched_arm_with_obstacle_on_base():
    arm = PlanarArm()
    q = np.zeros(6)
    r = 0.5
    clearance = arm.clearances(q, [0.0, 0.0], r)  # a single circle may be 1-D / scalar
    assert clearance.shape == (6, 1)
    assert np.all(np.isfinite(clearance))
    assert clearance[0, 0] == pytest.approx(-r, abs=1e-12)
    np.testing.assert_allclose(clearance[:, 0], 2.0 * np.arange(6) - r, atol=1e-12)
    batched = arm.clearances_batch(q[None], [[[0.0, 0.0]]], [[r]])
    assert np.all(np.isfinite(batched))
    np.testing.assert_allclose(batched[0], clearance, atol=TOL)


def test_folded_arm_clearances_are_finite():
    arm = PlanarArm()
    q = np.array([0.0, np.pi, np.pi, np.pi, np.pi, np.pi])
    clearance = arm.clearances(q, [[0.0, 0.0], [0.0, 1.0], [3.0, 1.0]], [0.5, 0.5, 1.0])
    assert np.all(np.isfinite(clearance))
    np.testing.assert_allclose(clearance[:, 0], -0.5, atol=1e-12)  # every link passes through the base
    np.testing.assert_allclose(clearance[:, 1], -0.5, atol=1e-12)  # ... and through (0, 1)
    np.testing.assert_allclose(clearance[:, 2], 2.0, atol=1e-12)


def test_clearances_with_no_obstacles():
    arm = PlanarArm()
    clearance = arm.clearances(np.zeros(6), np.zeros((0, 2)), np.zeros(0))
    assert clearance.shape == (6, 0)


def test_clearances_batch_shape_and_kernel():
    rng = np.random.default_rng(11)
    arm = PlanarArm([1.0, 2.0, 1.5, 0.5])
    batch, k = 7, 3
    q = rng.uniform(-np.pi, np.pi, size=(batch, 4))
    centers = rng.uniform(-5, 5, size=(batch, k, 2))
    radii = rng.uniform(0, 1, size=(batch, k))
    out = arm.clearances_batch(q, centers, radii)
    assert out.shape == (batch, 4, k)
    np.testing.assert_array_equal(out, clearances_batch(arm.joint_positions_batch(q), centers, radii))
    for i in range(batch):
        np.testing.assert_allclose(out[i], arm.clearances(q[i], centers[i], radii[i]), atol=TOL)


# ----------------------------------------------------------------------------------------------------------
# Input validation
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "lengths",
    [
        [1.0, -1.0],
        [1.0, 0.0],
        [np.nan, 1.0],
        [1.0, np.inf],
        [2.0],
        [],
        [[1.0, 2.0], [3.0, 4.0]],
    ],
)
def test_bad_link_lengths_raise(lengths):
    with pytest.raises(ValueError, match="link_lengths"):
        PlanarArm(lengths)
    with pytest.raises(ValueError, match="link_lengths"):
        validate_link_lengths(lengths)


@pytest.mark.parametrize("q", [np.zeros(5), np.zeros(7), np.zeros((1, 6)), 0.0, [[0.0] * 6]])
def test_wrong_q_shape_raises(q):
    arm = PlanarArm()
    for method in (arm.fk, arm.joint_poses, arm.joint_positions, arm.jacobian):
        with pytest.raises(ValueError, match="q"):
            method(q)
    with pytest.raises(ValueError, match="q"):
        arm.point_jacobian(q, 0, 0.5)
    with pytest.raises(ValueError, match="q"):
        arm.clearances(q, [[0.0, 0.0]], [1.0])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_q_raises(bad):
    arm = PlanarArm()
    q = np.zeros(6)
    q[3] = bad
    with pytest.raises(ValueError, match="q must be finite"):
        arm.fk(q)
    with pytest.raises(ValueError, match="q must be finite"):
        arm.point_jacobian(q, 5, 1.0)
    with pytest.raises(ValueError, match="q must be finite"):
        arm.joint_positions_batch(q[None])
    with pytest.raises(ValueError, match="q must be finite"):
        arm.jacobian_batch(np.stack([np.zeros(6), q]))


def test_validate_q_uses_given_name():
    arm = PlanarArm()
    with pytest.raises(ValueError, match="target"):
        arm.validate_q(np.zeros(3), name="target")
    with pytest.raises(ValueError, match="target"):
        arm.validate_q_batch(np.zeros(6), name="target")


@pytest.mark.parametrize("q", [np.zeros(6), np.zeros((3, 5)), np.zeros((2, 3, 6))])
def test_wrong_batch_q_shape_raises(q):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="q"):
        arm.joint_positions_batch(q)
    with pytest.raises(ValueError, match="q"):
        arm.jacobian_batch(q)
    with pytest.raises(ValueError, match="q"):
        arm.point_jacobian_batch(q, 0, 0.5)


@pytest.mark.parametrize("link", [-1, 6, 100, 1.0, "2", None])
def test_link_out_of_range_raises(link):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="link"):
        arm.point_jacobian(np.zeros(6), link, 0.5)


@pytest.mark.parametrize("link", [-1, 6, [0, 6], [-1, 2]])
def test_batch_link_out_of_range_raises(link):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="link"):
        arm.point_jacobian_batch(np.zeros((2, 6)), link, 0.5)


@pytest.mark.parametrize("s", [-0.1, 1.0 + 1e-9, 2.0, np.nan, np.inf])
def test_s_outside_unit_interval_raises(s):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="s must"):
        arm.point_jacobian(np.zeros(6), 2, s)
    with pytest.raises(ValueError, match="s must"):
        arm.point_jacobian_batch(np.zeros((2, 6)), 2, s)
    with pytest.raises(ValueError, match="s must"):
        arm.point_jacobian_batch(np.zeros((2, 6)), 2, [0.5, s])


@pytest.mark.parametrize("radii", [[-0.1], [np.nan], [np.inf]])
def test_bad_radii_raise(radii):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="radii"):
        arm.clearances(np.zeros(6), [[1.0, 1.0]], radii)
    with pytest.raises(ValueError, match="radii"):
        validate_circles([[1.0, 1.0]], radii)


@pytest.mark.parametrize("radii", [[1.0, 2.0], [[1.0]], []])
def test_radii_wrong_shape_raises(radii):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="radii"):
        arm.clearances(np.zeros(6), [[1.0, 1.0]], radii)


@pytest.mark.parametrize("centers", [[[1.0, 2.0, 3.0]], [1.0, 2.0, 3.0], np.zeros((1, 2, 2)), [[np.nan, 0.0]]])
def test_bad_centers_raise(centers):
    arm = PlanarArm()
    radii = np.ones(np.asarray(centers).reshape(-1, np.asarray(centers).shape[-1]).shape[0])
    with pytest.raises(ValueError, match="centers"):
        arm.clearances(np.zeros(6), centers, radii)


@pytest.mark.parametrize(
    ("centers", "radii"),
    [
        (np.zeros((3, 2)), np.zeros((3,))),  # missing batch axis
        (np.zeros((2, 2, 2)), np.zeros((2, 2))),  # batch size mismatch with q (3)
        (np.zeros((3, 2, 3)), np.zeros((3, 2))),  # last axis not 2
    ],
)
def test_batch_bad_centers_shape_raises(centers, radii):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="centers"):
        arm.clearances_batch(np.zeros((3, 6)), centers, radii)


@pytest.mark.parametrize("radii", [np.zeros((3,)), np.zeros((3, 3)), np.zeros((2, 2))])
def test_batch_radii_wrong_shape_raises(radii):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="radii"):
        arm.clearances_batch(np.zeros((3, 6)), np.zeros((3, 2, 2)), radii)


# ----------------------------------------------------------------------------------------------------------
# Input checks of the batched methods (these once were gaps in arm.py).
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("radius", [-1.0, np.nan])
def test_batch_bad_radii_values_raise(radius):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="radii"):
        arm.clearances_batch(np.zeros((1, 6)), np.zeros((1, 1, 2)), np.full((1, 1), radius))


def test_batch_non_finite_centers_raise():
    arm = PlanarArm()
    with pytest.raises(ValueError, match="centers"):
        arm.clearances_batch(np.zeros((1, 6)), np.full((1, 1, 2), np.nan), np.ones((1, 1)))


@pytest.mark.parametrize("link", [True, False])
def test_bool_link_raises_naming_link(link):
    arm = PlanarArm()
    with pytest.raises(ValueError, match="link"):
        arm.point_jacobian(np.zeros(6), link, 0.5)


def test_batch_non_integer_link_raises():
    arm = PlanarArm()
    with pytest.raises(ValueError, match="link"):
        arm.point_jacobian_batch(np.zeros((1, 6)), 1.7, 0.5)


def test_batch_link_and_s_of_wrong_length_raise():
    arm = PlanarArm()
    with pytest.raises(ValueError, match="link"):
        arm.point_jacobian_batch(np.zeros((3, 6)), np.array([0, 1]), 0.5)
    with pytest.raises(ValueError, match="s must"):
        arm.point_jacobian_batch(np.zeros((3, 6)), 1, np.array([0.5, 0.5]))


def test_no_obstacles_gives_empty_clearances():
    assert PlanarArm().clearances(np.zeros(6), [], []).shape == (6, 0)
