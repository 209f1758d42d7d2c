"""Circular obstacles: their motion rules. Geometry against the arm lives in :mod:`redundant_avoid_env.arm`.

Obstacles move at constant velocity (units per step) inside the square workspace ``[-w, w]²`` and bounce
off its walls (mirror reflection). Optionally they also bounce off a keep-out disc around the arm's base:
the base cannot move, so an obstacle sweeping over it would make any episode a forced collision.
Every function is pure and batched: ``centers (N, K, 2)``, ``velocities (N, K, 2)``, ``radii (N, K)``.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .arm import FloatArray


def advance_obstacles(
    centers: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    half_width: float,
    base_keepout: FloatArray | float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """One step of motion with wall (and base keep-out) reflections; returns new ``(centers, velocities)``
    (:func:`.kernels.advance_obstacle` for every obstacle).

    Args:
        centers, velocities, radii: the obstacles, batched ``(N, K, ...)``.
        half_width: the workspace is ``[-half_width, half_width]²``; an obstacle's disc stays inside it.
        base_keepout: radius ``(N, K)`` or scalar of a disc around the base that obstacle centres bounce off;
            0 disables it.
    """
    centers = np.array(centers, dtype=np.float64)
    velocities = np.array(np.broadcast_to(velocities, centers.shape), dtype=np.float64)
    shape = centers.shape[:-1]
    radii = np.array(np.broadcast_to(radii, shape), dtype=np.float64)
    keepout = np.array(np.broadcast_to(np.asarray(base_keepout, dtype=np.float64), shape))
    flat = (-1,) + centers.shape[-2:]
    moved, new_velocities = np.empty(centers.shape), np.empty(centers.shape)
    kernels.advance_obstacles_batch(centers.reshape(flat), velocities.reshape(flat), radii.reshape(flat[:-1]),
                                    float(half_width), keepout.reshape(flat[:-1]), moved.reshape(flat),
                                    new_velocities.reshape(flat))
    return moved, new_velocities


def keepout_radii(centers: FloatArray, radii: FloatArray, margin: float) -> FloatArray:
    """The base keep-out radius of each obstacle, ``min(radius + margin, |centre|)`` (never more than its start
    distance, so no obstacle jumps at its first step); 0 disables it where ``margin <= 0``."""
    if margin <= 0:
        return np.zeros_like(radii)
    return np.minimum(radii + margin, np.linalg.norm(centers, axis=-1))
