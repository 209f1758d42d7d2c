"""Test oracle: the link–circle geometry in numpy, independent of the package's compiled
``kernels.link_obstacle_gap`` (which ``arm.segment_closest_points`` and ``arm.clearances_batch`` now call)."""

from __future__ import annotations

import numpy as np

from redundant_avoid_env.arm import FloatArray


def segment_closest_points(joint_positions: FloatArray, centers: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``s (N, n, K)``, the fraction along each link of its point closest to each centre, and the distance."""
    start = joint_positions[:, :-1, None, :]  # (N, n, 1, 2)
    direction = joint_positions[:, 1:, None, :] - start
    offset = centers[:, None, :, :] - start  # (N, n, K, 2)
    length_sq = np.sum(direction * direction, axis=-1)
    s = np.clip(np.sum(offset * direction, axis=-1) / length_sq, 0.0, 1.0)
    gap = offset - s[..., None] * direction
    return s, np.sqrt(np.sum(gap * gap, axis=-1))


def clearances_batch(joint_positions: FloatArray, centers: FloatArray, radii: FloatArray) -> FloatArray:
    """Signed distance ``(N, n, K)`` from each link segment to each circle."""
    _, distance = segment_closest_points(joint_positions, centers)
    return distance - radii[:, None, :]
