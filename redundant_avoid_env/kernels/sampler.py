"""The ``strict`` protocol's rejection sampler, drawing from NumPy bit generators inside compiled code."""

from __future__ import annotations

import ctypes
import math

import numba.core.config
import numpy as np
from llvmlite import ir
from numba.core import types as nb_types
from numba.core.extending import intrinsic

from ._compile import _jit, _row

# Its settings as floats (``scenarios.strict_params``).
(S_RADIUS, S_SPEED_LOW, S_SPEED_HIGH, S_GOAL_MARGIN, S_START_CLEARANCE, S_GOAL_CLEARANCE, S_BASE_CLEARANCE,
 S_COORDINATE_RANGE, S_REACH, S_INNER_REACH, S_MAX_ATTEMPTS) = range(11)
N_SAMPLING_PARAMS = 11


def _next_double_python(function, state):  # the interpreted twin of the intrinsic (NUMBA_DISABLE_JIT=1)
    return ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p)(int(function))(int(state))


if numba.core.config.DISABLE_JIT:
    next_double = _next_double_python
else:
    @intrinsic
    def next_double(typingctx, function, state):  # pragma: no cover - compiled
        """``double next_double(void *state)`` of a NumPy ``BitGenerator``, called at its address (the
        bit generator's ``ctypes`` interface, as numba's own ``Generator`` support does): the generator's state
        advances in place, so the draws are the very numbers ``Generator.random()`` would give."""
        def codegen(context, builder, signature, args):
            function_type = ir.FunctionType(ir.DoubleType(), (ir.IntType(64),))
            pointer = builder.inttoptr(args[0], function_type.as_pointer())
            return builder.call(pointer, (args[1],))

        return nb_types.float64(nb_types.uint64, nb_types.uint64), codegen


@_row
def uniform(function, state, low, high):  # pragma: no cover - compiled
    """``Generator.uniform(low, high)``: NumPy's ``low + (high - low) · next_double``."""
    return low + (high - low) * next_double(function, state)


@_jit
def sample_strict_rows(bit_generators, lengths, s, q0, goal, centers, velocities, radii,
                       rejected):  # pragma: no cover - compiled
    """The ``strict`` protocol's rejection sampler for each row ``e``: draws candidates from generator ``e``
    (``bit_generators (R, 2)``: its ``next_double`` function and state addresses) until one is feasible and writes
    it into ``q0 (R, n)``, ``goal (R, 2)``, ``centers/velocities (R, K, 2)``, ``radii (R, K)``, with the number of
    rejected draws into ``rejected (R,)``. Returns the first row that found none in ``s[S_MAX_ATTEMPTS]`` draws, or
    -1.

    The draws are ``scenarios``' reading of the protocol, number for number: per candidate ``q0`` (uniform in
    ``[-π, π)``), the goal and the centres (uniform in ``[-c, c)``), the speeds and the headings; then the tests of
    ``scenarios.is_feasible`` in its order (goal within reach, goal and base clear, every link clear at the start,
    exact point–segment distances summed as there)."""
    n = lengths.shape[0]
    k_obs = radii.shape[1]
    c = s[S_COORDINATE_RANGE]
    status = -1
    for e in range(bit_generators.shape[0]):
        function = bit_generators[e, 0]
        state = bit_generators[e, 1]
        found = False
        attempts = 0
        while not found and attempts < s[S_MAX_ATTEMPTS]:
            for j in range(n):
                q0[e, j] = uniform(function, state, -np.pi, np.pi)
            goal[e, 0] = uniform(function, state, -c, c)
            goal[e, 1] = uniform(function, state, -c, c)
            for k in range(k_obs):
                centers[e, k, 0] = uniform(function, state, -c, c)
                centers[e, k, 1] = uniform(function, state, -c, c)
            for k in range(k_obs):
                velocities[e, k, 0] = uniform(function, state, s[S_SPEED_LOW], s[S_SPEED_HIGH])  # the speed, for now
            for k in range(k_obs):
                heading = uniform(function, state, -np.pi, np.pi)
                speed = velocities[e, k, 0]
                velocities[e, k, 0] = math.cos(heading) * speed
                velocities[e, k, 1] = math.sin(heading) * speed
                radii[e, k] = s[S_RADIUS]
            attempts += 1
            gx = goal[e, 0]
            gy = goal[e, 1]
            goal_norm = math.hypot(gx, gy)
            found = s[S_INNER_REACH] + s[S_GOAL_MARGIN] <= goal_norm <= s[S_REACH] - s[S_GOAL_MARGIN]
            for k in range(k_obs):
                cx = centers[e, k, 0]
                cy = centers[e, k, 1]
                if math.hypot(cx - gx, cy - gy) - radii[e, k] < s[S_GOAL_CLEARANCE]:
                    found = False
                if math.hypot(cx, cy) - radii[e, k] < s[S_BASE_CLEARANCE]:
                    found = False
            x = 0.0
            y = 0.0
            angle = np.pi / 2
            for j in range(n):
                if found:
                    angle += q0[e, j]
                    dx = lengths[j] * math.cos(angle)
                    dy = lengths[j] * math.sin(angle)
                    for k in range(k_obs):
                        cx = centers[e, k, 0]
                        cy = centers[e, k, 1]
                        t = min(max(((cx - x) * dx + (cy - y) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
                        if math.hypot(cx - x - t * dx, cy - y - t * dy) - radii[e, k] < s[S_START_CLEARANCE]:
                            found = False
                    x = x + dx
                    y = y + dy
        rejected[e] = attempts - 1
        if not found and status < 0:
            status = e
            break
    return status
