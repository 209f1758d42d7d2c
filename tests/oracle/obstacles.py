"""Test oracle: the numpy twin of the obstacles' motion (the package: ``kernels.advance_obstacle``).

Circular obstacles: their motion rules. Geometry against the arm lives in :mod:`redundant_avoid_env.arm`.

Obstacles move at constant velocity (units per step) inside the square workspace ``[-w, w]²`` and bounce
off its walls (mirror reflection). Optionally they also bounce off a keep-out disc around the arm's base:
the base cannot move, so an obstacle sweeping over it would make any episode a forced collision.
Every function is pure and batched: ``centers (N, K, 2)``, ``velocities (N, K, 2)``, ``radii (N, K)``.
"""

from __future__ import annotations

import numpy as np

from redundant_avoid_env.arm import FloatArray


def advance_obstacles(
    centers: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    half_width: float,
    base_keepout: FloatArray | float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """One step of motion with wall (and base keep-out) reflections; returns new ``(centers, velocities)``.

    Args:
        centers, velocities, radii: the obstacles, batched ``(N, K, ...)``.
        half_width: the workspace is ``[-half_width, half_width]²``; an obstacle's disc stays inside it.
        base_keepout: radius ``(N, K)`` or scalar of a disc around the base that obstacle centres bounce off;
            0 disables it.
    """
    moved = centers + velocities
    new_velocities = velocities.copy()
    limit = np.maximum(half_width - radii, 0.0)[..., None]  # (N, K, 1)
    over = moved > limit
    under = moved < -limit
    # Mirror the overshoot back inside; a static obstacle outside the box stays where it was put.
    moving = np.any(velocities != 0.0, axis=-1, keepdims=True)
    moved = np.where(over & moving, 2 * limit - moved, moved)
    moved = np.where(under & moving, -2 * limit - moved, moved)
    new_velocities = np.where((over | under) & moving, -new_velocities, new_velocities)

    keepout = np.broadcast_to(np.asarray(base_keepout, dtype=np.float64), radii.shape)
    if np.any(keepout > 0):
        distance = np.linalg.norm(moved, axis=-1)
        inside = (distance < keepout) & (keepout > 0) & moving[..., 0]
        if np.any(inside):
            radial = np.where(
                (distance > 1e-12)[..., None], moved / np.maximum(distance, 1e-12)[..., None], np.array([1.0, 0.0])
            )
            inward = np.sum(new_velocities * radial, axis=-1, keepdims=True)
            reflected = new_velocities - 2.0 * np.minimum(inward, 0.0) * radial
            new_velocities = np.where(inside[..., None], reflected, new_velocities)
            moved = np.where(inside[..., None], radial * keepout[..., None], moved)
    return moved, new_velocities


def keepout_radii(centers: FloatArray, radii: FloatArray, margin: float) -> FloatArray:
    """The base keep-out radius of each obstacle, ``min(radius + margin, |centre|)`` (never more than its start
    distance, so no obstacle jumps at its first step); 0 disables it where ``margin <= 0``."""
    if margin <= 0:
        return np.zeros_like(radii)
    return np.minimum(radii + margin, np.linalg.norm(centers, axis=-1))
