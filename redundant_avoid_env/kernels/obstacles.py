"""Obstacles in the task: their motion with wall and base keep-out bounces, the report's collision rule, and the
look-ahead clearance of the residual gate."""

from __future__ import annotations

import math

import numpy as np

from ._compile import _jit, _row
from .controller import report_point
from .geometry import joint_positions, link_gap, link_point_gap


@_row
def advance_obstacle(cx, cy, vx, vy, radius, half_width, keepout):  # pragma: no cover - compiled
    """One step of an obstacle at constant velocity: mirror bounce off the walls of ``[-w, w]²`` (its disc stays
    inside), then off the base keep-out disc of radius ``keepout`` (0: none). Static obstacles never move.
    Returns the new ``(cx, cy, vx, vy)``."""
    limit = max(half_width - radius, 0.0)
    moving = vx != 0.0 or vy != 0.0
    mx = cx + vx
    my = cy + vy
    nvx = vx
    nvy = vy
    if moving:
        if mx > limit:
            mx = 2 * limit - mx
            nvx = -vx
        elif mx < -limit:
            mx = -2 * limit - mx
            nvx = -vx
        if my > limit:
            my = 2 * limit - my
            nvy = -vy
        elif my < -limit:
            my = -2 * limit - my
            nvy = -vy
    if keepout > 0.0 and moving:
        d = math.sqrt(mx * mx + my * my)
        if d < keepout:
            if d > 1e-12:
                den = max(d, 1e-12)
                rx = mx / den
                ry = my / den
            else:
                rx = 1.0
                ry = 0.0
            inward = nvx * rx + nvy * ry
            f = 2.0 * min(inward, 0.0)
            nvx = nvx - f * rx
            nvy = nvy - f * ry
            mx = rx * keepout
            my = ry * keepout
    return mx, my, nvx, nvy


@_jit
def advance_obstacles_batch(centers, velocities, radii, half_width, keepout,  # pragma: no cover
                            new_centers, new_velocities):
    """:func:`advance_obstacle` over ``(N, K)`` obstacles."""
    for i in range(centers.shape[0]):
        for k in range(centers.shape[1]):
            mx, my, vx, vy = advance_obstacle(centers[i, k, 0], centers[i, k, 1], velocities[i, k, 0],
                                              velocities[i, k, 1], radii[i, k], half_width, keepout[i, k])
            new_centers[i, k, 0] = mx
            new_centers[i, k, 1] = my
            new_velocities[i, k, 0] = vx
            new_velocities[i, k, 1] = vy


@_row
def report_points_clearance(pos, centers, radii, active, i, collision_distance):  # pragma: no cover - compiled
    """The report's collision rule for row ``i``: returns ``(collision, clearance)``; a collision is any joint (base
    included) or link midpoint ``(p_i + p_{i+1}) / 2`` within ``collision_distance`` of an active centre; the
    clearance is the least gap minus radius over the report's checked points (base, joints, end-effector,
    midpoints ``p_i + ½ (p_{i+1} − p_i)``)."""
    n = pos.shape[1] - 1
    hit = False
    low = np.inf
    for k in range(centers.shape[1]):
        if not active[i, k]:
            continue
        cx = centers[i, k, 0]
        cy = centers[i, k, 1]
        for pt in range(2 * n + 1):
            if pt <= n:
                gx = pos[i, pt, 0] - cx
                gy = pos[i, pt, 1] - cy
            else:
                gx = 0.5 * (pos[i, pt - n, 0] + pos[i, pt - n - 1, 0]) - cx
                gy = 0.5 * (pos[i, pt - n, 1] + pos[i, pt - n - 1, 1]) - cy
            if math.sqrt(gx * gx + gy * gy) < collision_distance:
                hit = True
        for pt in range(2 * n + 1):
            link, s = report_point(pt, n)
            gap, _, _, _, _ = link_point_gap(pos[i, link, 0], pos[i, link, 1], pos[i, link + 1, 0],
                                             pos[i, link + 1, 1], s, cx, cy, radii[i, k])
            low = min(low, gap)
    return hit, low


@_row
def look_ahead_clearance(q, jv, centers, velocities, radii, active, i, lengths, max_joint_speed, qn,
                         pos):  # pragma: no cover
    """Smallest link clearance of row ``i`` after one step of the controller's own (normalized, clipped) command
    ``jv[i]``, every obstacle moved on by its velocity (bounces ignored); ``+inf`` without active obstacles.
    ``qn (n,)`` and ``pos (n + 1, 2)`` are work buffers (the stepped joints and their positions)."""
    n = q.shape[1]
    for j in range(n):
        qn[j] = q[i, j] + max_joint_speed * min(max(jv[i, j] / max_joint_speed, -1.0), 1.0)
    joint_positions(qn, lengths, pos)
    low = np.inf
    for link in range(n):
        for k in range(centers.shape[1]):
            if active[i, k]:
                low = min(low, link_gap(pos, link, centers[i, k, 0] + velocities[i, k, 0],
                                        centers[i, k, 1] + velocities[i, k, 1], radii[i, k]))
    return low
