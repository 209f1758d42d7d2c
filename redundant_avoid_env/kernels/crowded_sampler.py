"""The ``crowded`` protocol's rejection sampler (difficulty level 2), drawing from NumPy bit generators inside
compiled code as :mod:`.sampler` does for the ``strict`` protocol.

The draws are the Python reading of the protocol (the trap rule per obstacle, ``scenarios.trap._trap_candidate``,
filtered by ``scenarios.strict._is_feasible_one``; kept in ``tests/oracle/crowded.py``) number for number, and each
generator ends in the same state: ``Generator.uniform`` is ``low + (high - low) · next_double``,
``Generator.integers(m)`` NumPy's Lemire rejection on ``next_uint32`` (which PCG64 buffers in its own state).
In Python a level-2 reset drew ~10 candidates at ~90 µs each (a few dozen small numpy calls); compiled, a
candidate costs about a microsecond.
"""

from __future__ import annotations

import ctypes
import math

import numba.core.config
import numpy as np
from llvmlite import ir
from numba.core import types as nb_types
from numba.core.extending import intrinsic

from ._compile import _jit, _row
from .sampler import next_double, uniform

# The settings as floats (:func:`crowded_params`).
(P_RADIUS_LOW, P_RADIUS_HIGH, P_OTHER_RADIUS, P_DISTANCE_LOW, P_DISTANCE_HIGH, P_LATERAL, P_SPEED_LOW,
 P_SPEED_HIGH, P_GOAL_MARGIN, P_START_CLEARANCE, P_GOAL_CLEARANCE, P_BASE_CLEARANCE, P_REACH, P_INNER_REACH,
 P_MAX_ATTEMPTS) = range(15)
N_CROWDED_PARAMS = 15
#: Placement rules by code, in ``TRAP_PLACEMENTS`` order.
BASE_GOAL, EE_PATH, BEND = 0, 1, 2
PLACEMENT_CODES = {"base_goal": BASE_GOAL, "ee_path": EE_PATH, "bend": BEND}


def _next_uint32_python(function, state):  # the interpreted twin of the intrinsic (NUMBA_DISABLE_JIT=1)
    return ctypes.CFUNCTYPE(ctypes.c_uint32, ctypes.c_void_p)(int(function))(int(state))


if numba.core.config.DISABLE_JIT:
    next_uint32 = _next_uint32_python
else:
    @intrinsic
    def next_uint32(typingctx, function, state):  # pragma: no cover - compiled
        """``uint32_t next_uint32(void *state)`` of a NumPy ``BitGenerator`` at its address (PCG64 buffers the
        upper half of a 64-bit draw for the next call, in its own state: the same sequence as NumPy's)."""
        def codegen(context, builder, signature, args):
            function_type = ir.FunctionType(ir.IntType(32), (ir.IntType(64),))
            pointer = builder.inttoptr(args[0], function_type.as_pointer())
            return builder.call(pointer, (args[1],))

        return nb_types.uint32(nb_types.uint64, nb_types.uint64), codegen


@_row
def bounded_integer(uint32_function, state, high):  # pragma: no cover - compiled
    """``Generator.integers(high)`` for ``1 <= high < 2**32`` (int64): NumPy's ``buffered_bounded_lemire_uint32``
    on ``rng = high - 1``; ``high == 1`` draws nothing, as NumPy."""
    rng_excl = np.uint64(high)
    m = np.uint64(0)
    if high > 1:
        m = np.uint64(next_uint32(uint32_function, state)) * rng_excl
        leftover = m & np.uint64(0xFFFFFFFF)
        if leftover < rng_excl:
            threshold = (np.uint64(0xFFFFFFFF) - (rng_excl - np.uint64(1))) % rng_excl
            while leftover < threshold:
                m = np.uint64(next_uint32(uint32_function, state)) * rng_excl
                leftover = m & np.uint64(0xFFFFFFFF)
    return np.int64(m >> np.uint64(32))


@_row
def place_obstacle(f_double, f_uint32, state, q0, goal, goal_distance, positions, placements, p, k, centers,
                   velocities, radii):  # pragma: no cover - compiled
    """One obstacle of a trap candidate for the start ``q0`` (joint ``positions``) and ``goal``: its placement
    rule, where along its line, how far off it, its radius, speed and heading (``scenarios._trap_candidate``'s
    draws after the start's), into slot ``k``."""
    n = q0.shape[0]
    placement = placements[bounded_integer(f_uint32, state, placements.shape[0])]
    if placement == BASE_GOAL:
        fraction = uniform(f_double, state, 0.35, 0.75)
    else:
        fraction = uniform(f_double, state, 0.3, 0.7)
    offset = uniform(f_double, state, -p[P_LATERAL], p[P_LATERAL])
    if placement == BASE_GOAL:
        sx, sy, ex, ey = 0.0, 0.0, goal[0], goal[1]
    elif placement == EE_PATH:
        sx, sy, ex, ey = positions[n, 0], positions[n, 1], goal[0], goal[1]
    else:  # bend: from the middle joint towards its foot on the base-goal line
        sx, sy = positions[n // 2, 0], positions[n // 2, 1]
        ax, ay = goal[0] / goal_distance, goal[1] / goal_distance
        along = sx * ax + sy * ay
        ex, ey = ax * along, ay * along
    lx, ly = ex - sx, ey - sy
    length = math.hypot(lx, ly)
    nx, ny = 0.0, 0.0
    if length > 1e-9:
        nx, ny = -ly / length, lx / length
    centers[k, 0] = sx + fraction * lx + offset * nx
    centers[k, 1] = sy + fraction * ly + offset * ny
    radius = uniform(f_double, state, p[P_RADIUS_LOW], p[P_RADIUS_HIGH])
    radii[k] = radius if k == 0 else p[P_OTHER_RADIUS]  # (drawn for every obstacle, kept for the first)
    speed = uniform(f_double, state, p[P_SPEED_LOW], p[P_SPEED_HIGH])
    heading = uniform(f_double, state, -np.pi, np.pi)
    velocities[k, 0] = math.cos(heading) * speed
    velocities[k, 1] = math.sin(heading) * speed


@_row
def feasible(q0, goal, centers, radii, lengths, p):  # pragma: no cover - compiled
    """``scenarios._is_feasible_one`` under the ``crowded`` filter: goal within reach with margin, goal and base
    clear of every obstacle, every link clear of every obstacle at the start (the same sums in the same order)."""
    gx, gy = goal[0], goal[1]
    goal_norm = math.hypot(gx, gy)
    ok = p[P_INNER_REACH] + p[P_GOAL_MARGIN] <= goal_norm <= p[P_REACH] - p[P_GOAL_MARGIN]
    for k in range(radii.shape[0]):
        if math.hypot(centers[k, 0] - gx, centers[k, 1] - gy) - radii[k] < p[P_GOAL_CLEARANCE]:
            ok = False
        if math.hypot(centers[k, 0], centers[k, 1]) - radii[k] < p[P_BASE_CLEARANCE]:
            ok = False
    x, y, angle = 0.0, 0.0, np.pi / 2
    for j in range(lengths.shape[0]):
        if ok:
            angle += q0[j]
            dx, dy = lengths[j] * math.cos(angle), lengths[j] * math.sin(angle)
            for k in range(radii.shape[0]):
                cx, cy = centers[k, 0], centers[k, 1]
                t = min(max(((cx - x) * dx + (cy - y) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
                if math.hypot(cx - x - t * dx, cy - y - t * dy) - radii[k] < p[P_START_CLEARANCE]:
                    ok = False
            x, y = x + dx, y + dy
    return ok


@_jit
def sample_crowded_rows(bit_generators, lengths, placements, p, q0, goal, centers, velocities, radii,
                        rejected):  # pragma: no cover - compiled
    """For each row ``e``: ``crowded`` candidates drawn from generator ``e`` (``bit_generators (R, 3)``: its
    ``next_double``, state and ``next_uint32`` addresses, ``scenarios.bit_generator_addresses``) until one is :func:`feasible`, written into ``q0 (R, n)``,
    ``goal (R, 2)``, ``centers/velocities (R, K, 2)``, ``radii (R, K)``, with the rejected draws in ``rejected``.
    Returns the first row that found none in ``p[P_MAX_ATTEMPTS]`` draws, or -1."""
    n = lengths.shape[0]
    positions = np.zeros((n + 1, 2))
    status = -1
    for e in range(bit_generators.shape[0]):
        f_double, state, f_uint32 = bit_generators[e, 0], bit_generators[e, 1], bit_generators[e, 2]
        found = False
        attempts = 0
        while not found and attempts < p[P_MAX_ATTEMPTS]:
            for j in range(n):
                q0[e, j] = uniform(f_double, state, -np.pi, np.pi)
            goal_angle = uniform(f_double, state, -np.pi, np.pi)
            goal_distance = uniform(f_double, state, p[P_DISTANCE_LOW], p[P_DISTANCE_HIGH])
            goal[e, 0] = goal_distance * math.cos(goal_angle)
            goal[e, 1] = goal_distance * math.sin(goal_angle)
            # The joint positions as arm.joint_positions_batch: cumulative angles, then cumulative steps.
            cumulative = 0.0
            for j in range(n):
                cumulative += q0[e, j]
                angle = np.pi / 2 + cumulative
                positions[j + 1, 0] = positions[j, 0] + math.cos(angle) * lengths[j]
                positions[j + 1, 1] = positions[j, 1] + math.sin(angle) * lengths[j]
            # The other obstacles around the same start and goal take the goal's distance as np.hypot gives it.
            for k in range(radii.shape[1]):
                distance = goal_distance if k == 0 else math.hypot(goal[e, 0], goal[e, 1])
                place_obstacle(f_double, f_uint32, state, q0[e], goal[e], distance, positions, placements, p, k,
                               centers[e], velocities[e], radii[e])
            attempts += 1
            found = feasible(q0[e], goal[e], centers[e], radii[e], lengths, p)
        rejected[e] = attempts - 1
        if not found and status < 0:
            status = e
            break
    return status
