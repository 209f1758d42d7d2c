"""The ``drift`` protocol's rejection sampler (difficulty level 3,
:mod:`redundant_avoid_env.scenarios.drift`), drawing from NumPy bit generators inside compiled code."""

from __future__ import annotations

import math

import numpy as np

from ._compile import _jit
from .sampler import uniform

# The settings as floats (``scenarios.drift.DriftSampling.params``).
(D_GOAL_DISTANCE_LOW, D_GOAL_DISTANCE_HIGH, D_TRAP_RADIUS_LOW, D_TRAP_RADIUS_HIGH, D_RADIUS, D_LATERAL_OFFSET,
 D_DRIFT_OFFSET, D_SPEED_LOW, D_SPEED_HIGH, D_TRAP_SPEED_LOW, D_TRAP_SPEED_HIGH, D_HEADING_SPREAD, D_GOAL_MARGIN,
 D_START_CLEARANCE, D_GOAL_CLEARANCE, D_BASE_CLEARANCE, D_REACH, D_INNER_REACH, D_MAX_ATTEMPTS) = range(19)
N_DRIFT_PARAMS = 19


@_jit
def _place(function, state, positions, goal, lateral, n):  # pragma: no cover - compiled
    """A point off one of the trap rules' route lines (the rule, the fraction along the line and the signed offset
    off it, up to ``lateral``, drawn here): ``(x, y, nx, ny, offset)`` with the line's unit normal ``(nx, ny)``."""
    rule = min(int(uniform(function, state, 0.0, 3.0)), 2)
    fraction = uniform(function, state, 0.35, 0.75) if rule == 0 else uniform(function, state, 0.3, 0.7)
    offset = uniform(function, state, -lateral, lateral)
    gx, gy = goal[0], goal[1]
    if rule == 0:  # base_goal: from the base to the goal
        sx, sy, ex, ey = 0.0, 0.0, gx, gy
    elif rule == 1:  # ee_path: from the end-effector to the goal
        sx, sy, ex, ey = positions[n, 0], positions[n, 1], gx, gy
    else:  # bend: from the middle joint to its foot on the base-goal line
        sx, sy = positions[n // 2, 0], positions[n // 2, 1]
        norm = math.hypot(gx, gy)
        ax, ay = gx / norm, gy / norm
        along = sx * ax + sy * ay
        ex, ey = ax * along, ay * along
    lx, ly = ex - sx, ey - sy
    length = math.hypot(lx, ly)
    nx, ny = (-ly / length, lx / length) if length > 1e-9 else (0.0, 0.0)
    return sx + fraction * lx + offset * nx, sy + fraction * ly + offset * ny, nx, ny, offset


@_jit
def _feasible(lengths, s, q0, goal, centers, radii):  # pragma: no cover - compiled
    """``scenarios.is_feasible``'s tests on one candidate: goal within reach, goal and base clear, links clear."""
    gx, gy = goal[0], goal[1]
    goal_norm = math.hypot(gx, gy)
    if not s[D_INNER_REACH] + s[D_GOAL_MARGIN] <= goal_norm <= s[D_REACH] - s[D_GOAL_MARGIN]:
        return False
    for k in range(radii.shape[0]):
        if math.hypot(centers[k, 0] - gx, centers[k, 1] - gy) - radii[k] < s[D_GOAL_CLEARANCE]:
            return False
        if math.hypot(centers[k, 0], centers[k, 1]) - radii[k] < s[D_BASE_CLEARANCE]:
            return False
    x, y, angle = 0.0, 0.0, np.pi / 2
    for j in range(lengths.shape[0]):
        angle += q0[j]
        dx, dy = lengths[j] * math.cos(angle), lengths[j] * math.sin(angle)
        for k in range(radii.shape[0]):
            cx, cy = centers[k, 0], centers[k, 1]
            t = min(max(((cx - x) * dx + (cy - y) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
            if math.hypot(cx - x - t * dx, cy - y - t * dy) - radii[k] < s[D_START_CLEARANCE]:
                return False
        x, y = x + dx, y + dy
    return True


@_jit
def sample_drift_rows(bit_generators, lengths, s, q0, goal, centers, velocities, radii,
                      rejected):  # pragma: no cover - compiled
    """The ``drift`` protocol's rejection sampler, one instance per row ``e`` drawn from generator ``e``
    (``bit_generators (R, 2)``, :func:`~.scenarios.bit_generator_addresses`) into ``q0 (R, n)``, ``goal (R, 2)``,
    ``centers/velocities (R, K, 2)``, ``radii (R, K)``; the rejected draws into ``rejected (R,)``. Returns the
    first row that found none in ``s[D_MAX_ATTEMPTS]`` draws, or -1.

    Per candidate: ``n`` joints in ``[-π, π)``, the goal's angle and distance, then per obstacle its rule,
    position, speed and heading (the trap: radius and a random heading; a drifter: across its line, away from
    the side it starts on)."""
    n = lengths.shape[0]
    k_obs = radii.shape[1]
    positions = np.zeros((n + 1, 2))
    for e in range(bit_generators.shape[0]):
        function, state = bit_generators[e, 0], bit_generators[e, 1]
        attempts = 0
        found = False
        while not found and attempts < s[D_MAX_ATTEMPTS]:
            attempts += 1
            angle = np.pi / 2
            for j in range(n):
                q0[e, j] = uniform(function, state, -np.pi, np.pi)
                angle += q0[e, j]
                positions[j + 1, 0] = positions[j, 0] + lengths[j] * math.cos(angle)
                positions[j + 1, 1] = positions[j, 1] + lengths[j] * math.sin(angle)
            goal_angle = uniform(function, state, -np.pi, np.pi)
            distance = uniform(function, state, s[D_GOAL_DISTANCE_LOW], s[D_GOAL_DISTANCE_HIGH])
            goal[e, 0], goal[e, 1] = distance * math.cos(goal_angle), distance * math.sin(goal_angle)
            for k in range(k_obs):
                lateral = s[D_LATERAL_OFFSET] if k == 0 else s[D_DRIFT_OFFSET]
                x, y, nx, ny, offset = _place(function, state, positions, goal[e], lateral, n)
                centers[e, k, 0], centers[e, k, 1] = x, y
                if k == 0:
                    radii[e, k] = uniform(function, state, s[D_TRAP_RADIUS_LOW], s[D_TRAP_RADIUS_HIGH])
                    speed = uniform(function, state, s[D_TRAP_SPEED_LOW], s[D_TRAP_SPEED_HIGH])
                    heading = uniform(function, state, -np.pi, np.pi)
                else:
                    radii[e, k] = s[D_RADIUS]
                    speed = uniform(function, state, s[D_SPEED_LOW], s[D_SPEED_HIGH])
                    side = -1.0 if offset > 0.0 else 1.0  # towards the line and across it
                    heading = (math.atan2(side * ny, side * nx)
                               + uniform(function, state, -s[D_HEADING_SPREAD], s[D_HEADING_SPREAD]))
                velocities[e, k, 0], velocities[e, k, 1] = speed * math.cos(heading), speed * math.sin(heading)
            found = _feasible(lengths, s, q0[e], goal[e], centers[e], radii[e])
        rejected[e] = attempts - 1
        if not found:
            return e
    return -1
