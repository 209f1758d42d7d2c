"""The compiled geometry (``kernels.geometry``): where a link meets an obstacle, written once.

``link_obstacle_gap`` is checked against a brute-force numpy reference (the segment sampled densely), its normal
against the direction from the centre to the closest point, and the degenerate centre-on-the-link case against the
documented left normal; the package's users of it (``arm.clearances_batch``, the shield) against the independent
numpy oracle, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from redundant_avoid_env import arm, kernels, safety
from tests.oracle.geometry import clearances_batch as oracle_clearances


def _brute_force_gap(a: np.ndarray, b: np.ndarray, c: np.ndarray, radius: float) -> tuple[float, np.ndarray]:
    s = np.linspace(0.0, 1.0, 200_001)
    points = a + s[:, None] * (b - a)
    distance = np.linalg.norm(points - c, axis=1)
    best = int(np.argmin(distance))
    return float(distance[best] - radius), points[best]


@pytest.mark.parametrize("seed", range(20))
def test_link_obstacle_gap_is_the_segment_circle_distance(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b, c = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
    radius = float(rng.uniform(0.0, 1.0))
    gap, s, px, py, nx, ny = kernels.link_obstacle_gap(*a, *b, *c, radius)
    expected_gap, expected_point = _brute_force_gap(a, b, c, radius)
    assert gap == pytest.approx(expected_gap, abs=1e-6)
    assert 0.0 <= s <= 1.0
    np.testing.assert_allclose([px, py], a + s * (b - a), atol=1e-12)
    np.testing.assert_allclose([px, py], expected_point, atol=1e-4)
    normal = np.array([nx, ny])
    assert np.linalg.norm(normal) == pytest.approx(1.0)
    np.testing.assert_allclose(normal, (np.array([px, py]) - c) / np.linalg.norm(np.array([px, py]) - c), atol=1e-12)
    # The point form at the same fraction agrees (to the last bits) and returns the same point and normal.
    point_gap, qx, qy, mx, my = kernels.link_point_gap(*a, *b, s, *c, radius)
    assert point_gap == pytest.approx(gap, abs=1e-12)
    assert (qx, qy, mx, my) == (px, py, nx, ny)


def test_centre_on_the_link_gives_the_left_normal() -> None:
    gap, s, px, py, nx, ny = kernels.link_obstacle_gap(0.0, 0.0, 2.0, 0.0, 1.0, 0.0, 0.5)
    assert (gap, s, px, py) == (-0.5, 0.5, 1.0, 0.0)
    assert (nx, ny) == (-0.0, 1.0)  # the link a -> b points along +x: its left normal is +y


def test_the_ends_of_the_link_clamp() -> None:
    gap, s, *_ = kernels.link_obstacle_gap(0.0, 0.0, 1.0, 0.0, -3.0, 4.0, 1.0)
    assert (s, gap) == (0.0, 4.0)
    gap, s, *_ = kernels.link_obstacle_gap(0.0, 0.0, 1.0, 0.0, 4.0, 4.0, 0.0)
    assert (s, gap) == (1.0, 5.0)


def test_joint_jacobian_column_matches_finite_differences() -> None:
    # Rotating the point p about the joint at j by dq moves it by perp(p - j) dq.
    p, j, dq = np.array([1.3, -0.4]), np.array([0.2, 0.5]), 1e-7
    rotation = np.array([[np.cos(dq), -np.sin(dq)], [np.sin(dq), np.cos(dq)]])
    moved = j + rotation @ (p - j)
    np.testing.assert_allclose(kernels.joint_jacobian_column(*p, *j), (moved - p) / dq, atol=1e-6)


def test_damped_two_rows_is_the_damped_pseudo_inverse() -> None:
    rng = np.random.default_rng(0)
    jac = rng.normal(size=(2, 6))
    out = np.empty((6, 2))
    kernels.damped_two_rows(jac, 6, 0.3, out)
    np.testing.assert_allclose(out, jac.T @ np.linalg.inv(jac @ jac.T + 0.09 * np.eye(2)), atol=1e-12)


def test_arm_clearances_are_the_numpy_oracle_bit_for_bit() -> None:
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (50, 6))
    positions = arm.joint_positions_batch(q, np.full(6, 2.0))
    centers, radii = rng.uniform(-8, 8, (50, 4, 2)), rng.uniform(0.2, 1.5, (50, 4))
    np.testing.assert_array_equal(arm.clearances_batch(positions, centers, radii),
                                  oracle_clearances(positions, centers, radii))


def test_the_shield_uses_the_public_geometry() -> None:
    assert safety.link_gap is kernels.link_gap
    assert not hasattr(kernels, "_segment_gap")
