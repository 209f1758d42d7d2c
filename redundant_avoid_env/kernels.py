"""The hot path, written once: controller, obstacle motion, task step, reward terms, observation, link features.

Every quantity is a small compiled *row function* named after the concept it computes (numba ``njit``; run
``NUMBA_DISABLE_JIT=1`` to step through them as plain Python):

| concept | function |
|---|---|
| joint positions of ``q`` (``π/2 + cumsum(q)``), angle wrap | :func:`joint_positions`, :func:`wrap_angle` |
| damped least-squares / Moore–Penrose pseudo-inverse | :func:`damped_pseudo_inverse` |
| end-effector straight-line step and its joint velocity ``J_e⁺ ẋ_e`` | :func:`end_effector_motion` |
| exact link–circle clearances | :func:`segment_clearances` |
| critical points (``segments``, ``joints_and_midpoints``, ``every_link``) | :func:`critical_points` |
| priorities ``λ_k`` and row weights | :func:`priorities` |
| avoiding speed (constant or velocity damper, obstacle feed-forward) | :func:`avoiding_speed` |
| critical-point Jacobians | :func:`point_jacobians` |
| eq. 6 / eq. 8 combination, unilateral targets, optimal null-space tracking | :func:`combine` |
| joint-speed limit | :func:`limit_joint_speed` |
| the whole controller over batch rows | :func:`controller_rows` |
| obstacle motion with wall and base keep-out bounces | :func:`advance_obstacle` |
| collision rules (exact segment clearance / the report's joints and midpoints) | :func:`report_points_clearance` |
| reward terms (:data:`REWARD_TERMS`, one formula each) | :func:`reward_terms` |
| residual gates (``lambda``, ``look_ahead``) | :func:`look_ahead_clearance`, :func:`smooth_lambda` |
| observation, link features, obstacle sides | :func:`observe_rows`, :func:`link_features_row`, :func:`obstacle_sides_row` |
| the ``strict`` protocol's rejection sampler (draws and feasibility) | :func:`sample_strict_rows` |

Two batch entry points run them over rows: :func:`controller_batch` (``NullSpaceController``) and
:func:`task_update` (``BatchedTask``: load, step and observe in one pass: one compiled copy of the controller for
the env, the vector env and the evaluation protocols, and one dispatch per step). Settings reach the kernels as
float arrays indexed by the ``C_*`` (controller) and ``T_*`` (task) constants: one compiled signature for every
option combination (numba would compile once per distinct tuple of Python values otherwise).

The independent references are elsewhere: the GTSAM ``PlanarArm`` for kinematics, and a numpy twin of the
controller and task under ``tests/oracle/`` that the tests compare against.
"""

from __future__ import annotations

import ctypes
import math

import numba.core.config
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.core import types as nb_types
from numba.core.extending import intrinsic

from ._jit import njit  # numba's njit, with a cache that survives a read-only file system

_jit = njit(cache=True, error_model="numpy")
# Row functions are inlined into the loops that call them (numba IR inlining). Every array a row function
# receives, and every view taken per row, costs an atomic reference-count increment and decrement per call
# unless numba prunes them, which it does for simple functions with one exit only (perf: ~80% of the step's
# time went there). Hence the row loops live in controller_rows / observe_rows with their buffers bound once
# per call, and no inlined row function returns early.
_row = njit(cache=True, error_model="numpy", inline="always")
_EPS = 2.220446049250313e-16


# Reference counting, switched off where it is provably not needed. Every array an inlined row function receives
# is bound to a new variable and counted (an atomic increment and decrement on its memory's counter); numba prunes
# the pairs only in simple control flow, and with a row loop around calls with many buffer arguments ~20 % of the
# step went to those atomics (perf: NRT_incref / NRT_decref). ``borrowed`` gives the loops views that carry no
# counter (a null meminfo, which NRT_incref and NRT_decref skip and LLVM folds away); they are used only within
# the call, while the owners are alive: the caller's arrays, and the work buffers held by ``keep_alive`` until
# after the loop. (Never returned to Python: a borrowed view owns nothing.)
if numba.core.config.DISABLE_JIT:
    def borrowed(arrays):
        return arrays

    def keep_alive(arrays):
        return None
else:
    def _without_counter(context, builder, array_type, value):
        array = context.make_array(array_type)(context, builder, value=value)
        array.meminfo = cgutils.get_null_value(array.meminfo.type)
        array.parent = cgutils.get_null_value(array.parent.type)
        return array._getvalue()

    @intrinsic
    def borrowed(typingctx, arrays):  # pragma: no cover - compiled
        """An array, or a tuple of arrays, as views without a reference count (see above)."""
        if isinstance(arrays, nb_types.Array):
            def codegen(context, builder, signature, args):
                return _without_counter(context, builder, signature.args[0], args[0])
        elif isinstance(arrays, nb_types.BaseTuple) and all(isinstance(a, nb_types.Array) for a in arrays):
            def codegen(context, builder, signature, args):
                views = [_without_counter(context, builder, a, builder.extract_value(args[0], k))
                         for k, a in enumerate(signature.args[0])]
                return context.make_tuple(builder, signature.return_type, views)
        else:
            return None
        return arrays(arrays), codegen

    @intrinsic
    def keep_alive(typingctx, arrays):  # pragma: no cover - compiled
        """A use of ``arrays`` (no code): numba keeps a variable, and what it owns, until its last use."""
        def codegen(context, builder, signature, args):
            return context.get_dummy_value()

        return nb_types.none(arrays), codegen

# ----------------------------------------------------------------------------------------------------------
# Settings as float arrays
# ----------------------------------------------------------------------------------------------------------

C_PRIORITY, C_AVOID_TASK, C_LAMBDA_MODE, C_ALPHA, C_SPEED_MODE, C_AVOID_SPEED, C_AVOID_GAIN = 0, 1, 2, 3, 4, 5, 6
C_MAX_AVOID, C_FEEDFORWARD, C_UNILATERAL, C_SAFETY, C_INFLUENCE, C_EE_SPEED, C_DAMPING = 7, 8, 9, 10, 11, 12, 13
C_MAX_JOINT_SPEED, C_CHECKED, C_EE_NULL, C_EE_WAYPOINTS = 14, 15, 16, 17
N_CONTROLLER_PARAMS = 18

#: ``ControllerConfig`` option values as the codes the kernels branch on.
CODES = {
    "priority": {"avoid_first": 0.0, "ee_first": 1.0},
    "avoid_task": {"normal": 0.0, "full": 1.0},
    "lambda_mode": {"smooth": 0.0, "constant": 1.0},
    "avoid_speed_mode": {"proximity": 0.0, "constant": 1.0},
    "checked_points": {"segments": 0.0, "joints_and_midpoints": 1.0, "every_link": 2.0},
    "ee_in_null_space": {"projected": 0.0, "optimal": 1.0},
    "ee_waypoints": {"exact": 0.0, "intermediate": 1.0, "intermediate_unrounded": 2.0},
}
_CONTROLLER_FIELDS = (
    (C_PRIORITY, "priority"), (C_AVOID_TASK, "avoid_task"), (C_LAMBDA_MODE, "lambda_mode"), (C_ALPHA, "alpha"),
    (C_SPEED_MODE, "avoid_speed_mode"), (C_AVOID_SPEED, "avoid_speed"), (C_AVOID_GAIN, "avoid_gain"),
    (C_MAX_AVOID, "max_avoid_speed"), (C_FEEDFORWARD, "obstacle_feedforward"), (C_UNILATERAL, "unilateral"),
    (C_SAFETY, "safety_distance"), (C_INFLUENCE, "influence_distance"), (C_EE_SPEED, "ee_speed"),
    (C_DAMPING, "damping"), (C_MAX_JOINT_SPEED, "max_joint_speed"), (C_CHECKED, "checked_points"),
    (C_EE_NULL, "ee_in_null_space"), (C_EE_WAYPOINTS, "ee_waypoints"),
)


def controller_params(config: object) -> np.ndarray:
    """A ``ControllerConfig`` as the kernels' ``(N_CONTROLLER_PARAMS,)`` read-only float array."""
    p = np.zeros(N_CONTROLLER_PARAMS)
    for index, name in _CONTROLLER_FIELDS:
        value = getattr(config, name)
        p[index] = CODES[name][value] if name in CODES else float(value)
    p.setflags(write=False)
    return p


# Task settings. Action modes: 0 joint velocity, 1 residual, 2 the controller's raw command (the evaluation
# protocols: no normalization, no speed clip). Collision rules: 0 exact segment clearance, 1 the report's
# joints and link midpoints within T_REPORT_DISTANCE of an obstacle centre. Gates: 0 none, 1 λ, 2 look-ahead.
(T_ACTION_MODE, T_MAX_JOINT_SPEED, T_RESIDUAL_SCALE, T_TOLERANCE, T_TERMINATE, T_HALF_WIDTH, T_WRAP, T_GATE,
 T_GATE_LOW, T_GATE_HIGH, T_COLLISION_RULE, T_REPORT_DISTANCE, T_LINK_FEATURES, T_CLEARANCE_CLIP, T_REACH,
 T_PROXIMITY_MARGIN, T_BASE_KEEPOUT, T_SIDE_FEATURES) = range(18)
N_TASK_PARAMS = 18
ACTION_JOINT_VELOCITY, ACTION_RESIDUAL, ACTION_CONTROLLER = 0.0, 1.0, 2.0

#: The reward terms, in the order of the kernels' weight array and output rows (``info["reward_<term>"]``);
#: each has one formula in :func:`reward_terms` and a weight field of ``task.RewardWeights``.
REWARD_TERMS = ("progress", "success", "collision", "action", "smoothness", "proximity")
R_PROGRESS, R_SUCCESS, R_COLLISION, R_ACTION, R_SMOOTHNESS, R_PROXIMITY = range(len(REWARD_TERMS))

# Rows of the step's packed outputs (one allocation per kind instead of one per array).
F_GOAL_DISTANCE, F_LAMBDA, F_MIN_CLEARANCE, F_EPISODE_MIN, F_PATH_LENGTH, F_REWARD, F_COST = range(7)
F_TERMS = 7  # then one row per reward term
N_FLOAT_ROWS = F_TERMS + len(REWARD_TERMS)
I_CRITICAL_OBSTACLE, I_CRITICAL_LINK, I_N_COLLISIONS, I_ELAPSED = range(4)
B_COLLISION, B_REACHED, B_TERMINATED, B_SUCCESS, B_COLLIDED = range(5)
J_Q, J_JOINT_VELOCITY, J_COMMAND, J_CONTROLLER_ACTION = range(4)


# ----------------------------------------------------------------------------------------------------------
# Small pieces
# ----------------------------------------------------------------------------------------------------------


@_row
def wrap_angle(x):  # pragma: no cover - compiled
    """``np.mod(x + π, 2π) - π``: numba's float ``%`` is Python's floor modulo, as numpy's. Inside ``[0, 2π)`` the
    modulo is the number itself (exactly), which spares the call for nearly every angle."""
    shifted = x + np.pi
    if not 0.0 <= shifted < 2 * np.pi:
        shifted = shifted % (2 * np.pi)
    return shifted - np.pi


@_row
def smooth_lambda(clearance, safety_distance, influence_distance):  # pragma: no cover - compiled
    """1 below ``d_m``, 0 beyond ``d_i``, a half cosine between: continuous with continuous slope."""
    x = (clearance - safety_distance) / (influence_distance - safety_distance)
    value = 0.0  # x >= 1: the formula's exact value there (cos(π) rounds to -1), without calling cos
    if x <= 0.0:
        value = 1.0
    elif not x >= 1.0:  # (NaN too: it stays NaN)
        value = 0.5 * (1.0 + math.cos(np.pi * x))
    return value


@_row
def joint_positions_at(q, i, lengths, pos):  # pragma: no cover - compiled
    """Base, joints and end-effector of row ``i`` of ``q (N, n)`` into ``pos[i] (n + 1, 2)``: angles
    ``π/2 + cumsum(q)``. (Whole arrays and a row index, as every row function of the step: a view per row would
    cost reference counting.)"""
    n = q.shape[1]
    cum = 0.0
    x = 0.0
    y = 0.0
    pos[i, 0, 0] = 0.0
    pos[i, 0, 1] = 0.0
    for j in range(n):
        cum = q[i, j] if j == 0 else cum + q[i, j]
        angle = np.pi / 2 + cum
        sx = math.cos(angle) * lengths[j]
        sy = math.sin(angle) * lengths[j]
        if j == 0:
            x = sx
            y = sy
        else:
            x = x + sx
            y = y + sy
        pos[i, j + 1, 0] = x
        pos[i, j + 1, 1] = y


@_row
def joint_positions(q, lengths, pos):  # pragma: no cover - compiled
    """:func:`joint_positions_at` of one row ``q (n,)`` into ``pos (n + 1, 2)``."""
    joint_positions_at(q[np.newaxis], 0, lengths, pos[np.newaxis])


@_row
def _pinv_svd(jac, m, n, out, w, qm):  # pragma: no cover - compiled
    """Moore–Penrose inverse of ``jac[:m, :n]`` into ``out[:n, :m]`` with numpy's cutoff ``1e-15 s_max``.

    One-sided Jacobi: rotate row pairs until orthogonal (``jac = Q W``, rows of ``W`` are ``s_i v_i``), then
    ``J⁺ = Σ_i v_i q_iᵀ / s_i`` over the kept singular values."""
    if m == 1:
        ss = 0.0
        for j in range(n):
            ss += jac[0, j] * jac[0, j]
        s = math.sqrt(ss)
        for j in range(n):
            out[j, 0] = (jac[0, j] / s) * (1.0 / s) if s > 0.0 else 0.0
    else:  # one exit, as in combine
        for r in range(m):
            for j in range(n):
                w[r, j] = jac[r, j]
            for c in range(m):
                qm[r, c] = 1.0 if r == c else 0.0
        for _sweep in range(8 if m == 2 else 30):
            rotated = False
            for a_row in range(m - 1):
                for b_row in range(a_row + 1, m):
                    alpha = 0.0
                    beta = 0.0
                    gamma = 0.0
                    for j in range(n):
                        alpha += w[a_row, j] * w[a_row, j]
                        beta += w[b_row, j] * w[b_row, j]
                        gamma += w[a_row, j] * w[b_row, j]
                    if gamma == 0.0 or abs(gamma) <= _EPS * math.sqrt(alpha) * math.sqrt(beta):
                        continue
                    rotated = True
                    zeta = (beta - alpha) / (2.0 * gamma)
                    if abs(zeta) > 1e150:
                        t = 0.5 / zeta
                    else:
                        t = 1.0 / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                        if zeta < 0.0:
                            t = -t
                    c = 1.0 / math.sqrt(1.0 + t * t)
                    s = c * t
                    for j in range(n):
                        a = w[a_row, j]
                        b = w[b_row, j]
                        w[a_row, j] = c * a - s * b
                        w[b_row, j] = s * a + c * b
                    for r in range(m):
                        a = qm[r, a_row]
                        b = qm[r, b_row]
                        qm[r, a_row] = c * a - s * b
                        qm[r, b_row] = s * a + c * b
            if not rotated:
                break
        s_max = 0.0
        for r in range(m):
            ss = 0.0
            for j in range(n):
                ss += w[r, j] * w[r, j]
            w[r, n] = math.sqrt(ss)  # the singular values, in the spare column
            s_max = max(s_max, w[r, n])
        cutoff = 1e-15 * s_max
        for j in range(n):
            for r in range(m):
                out[j, r] = 0.0
        for i in range(m):
            s = w[i, n]
            if s > cutoff:
                inv = 1.0 / s
                for j in range(n):
                    v = w[i, j] / s
                    for r in range(m):
                        out[j, r] += v * (inv * qm[r, i])


@_jit
def damped_pseudo_inverse(jac, m, n, damping, out, lu, rhs, w, qm):  # pragma: no cover - compiled
    """``J⁺ = Jᵀ (J Jᵀ + μ² I)⁻¹`` of ``jac[:m, :n]`` into ``out[:n, :m]``; ``μ = 0``: Moore–Penrose (SVD).

    Closed forms for one and two rows; LU with partial pivoting (LAPACK gesv's algorithm) for more."""
    if damping == 0.0:
        _pinv_svd(jac, m, n, out, w, qm)
        return
    mu2 = damping * damping
    if m == 1:
        g = 0.0
        for j in range(n):
            g += jac[0, j] * jac[0, j]
        den = g + mu2
        for j in range(n):
            out[j, 0] = jac[0, j] / den
        return
    if m == 2:
        g00 = 0.0
        g01 = 0.0
        g11 = 0.0
        for j in range(n):
            g00 += jac[0, j] * jac[0, j]
            g01 += jac[0, j] * jac[1, j]
            g11 += jac[1, j] * jac[1, j]
        a = g00 + mu2
        b = g01
        d = g11 + mu2
        det = a * d - b * b
        i00 = d / det
        i01 = -b / det
        i11 = a / det
        for j in range(n):
            out[j, 0] = jac[0, j] * i00 + jac[1, j] * i01
            out[j, 1] = jac[0, j] * i01 + jac[1, j] * i11
        return
    for r in range(m):
        for c in range(m):
            g = 0.0
            for j in range(n):
                g += jac[r, j] * jac[c, j]
            lu[r, c] = g + mu2 if r == c else g
        for j in range(n):
            rhs[r, j] = jac[r, j]
    for col in range(m):
        piv = col
        big = abs(lu[col, col])
        for r in range(col + 1, m):
            if abs(lu[r, col]) > big:
                big = abs(lu[r, col])
                piv = r
        if piv != col:
            for c in range(m):
                tmp = lu[col, c]
                lu[col, c] = lu[piv, c]
                lu[piv, c] = tmp
            for j in range(n):
                tmp = rhs[col, j]
                rhs[col, j] = rhs[piv, j]
                rhs[piv, j] = tmp
        inv_pivot = 1.0 / lu[col, col]
        for r in range(col + 1, m):
            f = lu[r, col] * inv_pivot
            if f != 0.0:
                for c in range(col + 1, m):
                    lu[r, c] -= f * lu[col, c]
                for j in range(n):
                    rhs[r, j] -= f * rhs[col, j]
    for r in range(m - 1, -1, -1):
        for j in range(n):
            acc = rhs[r, j]
            for c in range(r + 1, m):
                acc -= lu[r, c] * rhs[c, j]
            rhs[r, j] = acc / lu[r, r]
    for r in range(m):
        for j in range(n):
            out[j, r] = rhs[r, j]


# ----------------------------------------------------------------------------------------------------------
# The controller, one row at a time
# ----------------------------------------------------------------------------------------------------------


@_row
def controller_workspace(n, k_obs, every_link):  # pragma: no cover - compiled
    """The work buffers of :func:`controller_rows`, allocated once per call."""
    n_tasks = n * k_obs if every_link else k_obs
    m = max(2 * n_tasks, 2)
    ints = np.empty((2, n_tasks), dtype=np.int64)  # per task: link, obstacle
    tasks = np.empty((6, n_tasks))  # per task: s, clearance, weight, priority, speed, (spare)
    points = np.empty((3, n_tasks, 2))  # per task: point, normal, point velocity
    point_jac = np.empty((n_tasks, 2, n))
    rows = np.empty((3, m, n))  # task Jacobian, weighted task Jacobian, solver right-hand side
    vectors = np.empty((2, m))  # target, row weights
    joint = np.empty((4, n))  # avoiding velocity, end-effector velocity, scratch
    ee = np.empty((2, 2, n))  # J_e, J_e N
    pinvs = np.empty((3, n, max(m, 2)))  # J_e⁺, weighted task pinv, (J_e N)⁺
    square = np.empty((n, n))  # projector
    lu = np.empty((m, m))
    svd_w = np.empty((m, n + 1))
    svd_q = np.empty((m, m))
    s_all = np.empty((n, k_obs))
    # Split once per call, not per row: every view taken costs reference counting. The caller unpacks the
    # buffers into variables before its row loop and passes them by name (a tuple would be counted per row).
    return (ints[0], ints[1], tasks[0], tasks[1], tasks[2], tasks[3], tasks[4], points[0], points[1], point_jac,
            joint[1], ee[0], pinvs[0], lu, svd_w, svd_q, s_all, points[2], rows[0], rows[1], rows[2], vectors[0],
            vectors[1], joint[0], ee[1], pinvs[1], pinvs[2], square)


@_row
def end_effector_motion(pos, goal, i, ee_speed, waypoints, damping, je, jep, eev, lu, rhs, svd_w,
                        svd_q):  # pragma: no cover
    """The report's re-planned straight line of row ``i`` (``pos (N, n + 1, 2)``, ``goal (N, 2)``): the step toward
    the goal (at most ``ee_speed``), returned, and its least-squares joint velocity ``eev = J_e⁺ ẋ_e`` (``je`` the
    end-effector Jacobian, ``jep`` its pseudo-inverse).

    ``waypoints`` (``ControllerConfig.ee_waypoints``): 0 the exact step ``min(ee_speed, d)``; 1 / 2 the first of
    ``N = ⌊d / ee_speed⌋`` / ``d / ee_speed`` intermediate poses of the line, ``d / (N + 1)`` (a reading of the
    report's notebook, which re-plans ``N = distance / 0.5`` poses every frame)."""
    n = pos.shape[1] - 1
    ex = pos[i, n, 0]
    ey = pos[i, n, 1]
    for j in range(n):
        je[0, j] = -(ey - pos[i, j, 1])
        je[1, j] = ex - pos[i, j, 0]
    ox = goal[i, 0] - ex
    oy = goal[i, 1] - ey
    distance = math.sqrt(ox * ox + oy * oy)
    if waypoints == 0.0:
        scale = min(1.0, ee_speed / max(distance, 1e-12))
    elif ee_speed > 0.0:
        n_poses = math.floor(distance / ee_speed) if waypoints == 1.0 else distance / ee_speed
        scale = 1.0 / (n_poses + 1.0)
    else:
        scale = 0.0
    step0 = ox * scale
    step1 = oy * scale
    if damping != 0.0:
        # damped_pseudo_inverse's two-row closed form, written out: this runs for every row, and a call with
        # array arguments costs more than the formula.
        mu2 = damping * damping
        g00 = 0.0
        g01 = 0.0
        g11 = 0.0
        for j in range(n):
            g00 += je[0, j] * je[0, j]
            g01 += je[0, j] * je[1, j]
            g11 += je[1, j] * je[1, j]
        ga = g00 + mu2
        gd = g11 + mu2
        det = ga * gd - g01 * g01
        i00 = gd / det
        i01 = -g01 / det
        i11 = ga / det
        for j in range(n):
            jep[j, 0] = je[0, j] * i00 + je[1, j] * i01
            jep[j, 1] = je[0, j] * i01 + je[1, j] * i11
    else:  # damped_pseudo_inverse's μ = 0 path, inlined (a call keeps numba from pruning reference counts)
        _pinv_svd(je, 2, n, jep, svd_w, svd_q)
    for j in range(n):
        eev[j] = jep[j, 0] * step0 + jep[j, 1] * step1
    return step0, step1


@_row
def segment_clearances_at(pos, centers, radii, active, i, s_all, lclr):  # pragma: no cover - compiled
    """Exact clearance ``lclr[i] (n, K)`` of every link segment of row ``i`` to every circle (``+inf`` for inactive
    ones) and the fraction ``s_all (n, K)`` along the link of its closest point (``pos (N, n + 1, 2)``, ``centers
    (N, K, 2)``, ``radii/active (N, K)``, ``lclr (N, n, K)``)."""
    n = pos.shape[1] - 1
    k_obs = centers.shape[1]
    for link in range(n):
        sx = pos[i, link, 0]
        sy = pos[i, link, 1]
        dx = pos[i, link + 1, 0] - sx
        dy = pos[i, link + 1, 1] - sy
        length_sq = dx * dx + dy * dy
        for k in range(k_obs):
            offx = centers[i, k, 0] - sx
            offy = centers[i, k, 1] - sy
            s = (offx * dx + offy * dy) / length_sq
            if s < 0.0:
                s = 0.0
            elif s > 1.0:
                s = 1.0
            gx = offx - s * dx
            gy = offy - s * dy
            s_all[link, k] = s
            lclr[i, link, k] = math.sqrt(gx * gx + gy * gy) - radii[i, k] if active[i, k] else np.inf


@_row
def segment_clearances(pos, centers, radii, active, s_all, lclr):  # pragma: no cover - compiled
    """:func:`segment_clearances_at` of one row: ``pos (n + 1, 2)``, ``centers (K, 2)``, ``radii/active (K,)`` into
    ``lclr (n, K)``."""
    segment_clearances_at(pos[np.newaxis], centers[np.newaxis], radii[np.newaxis], active[np.newaxis], 0, s_all,
                          lclr[np.newaxis])


@_row
def report_point(pt, n):  # pragma: no cover - compiled
    """The report's checked point ``pt`` of an ``n``-link arm as ``(link, s)``, the point ``p_link + s (p_link+1 −
    p_link)``: ``pt < n`` the base and joints, ``pt == n`` the end-effector, then the ``n`` link midpoints.
    (Scalars only: an inlined call with array arguments would cost reference counting per point.)"""
    link = pt - n - 1
    s = 0.5
    if pt < n:
        link = pt
        s = 0.0
    elif pt == n:
        link = n - 1
        s = 1.0
    return link, s


@_row
def critical_points(pos, centers, radii, active, i, mode, s_all, lclr, clink, tk, cs, cclr, cpt,
                    cnorm):  # pragma: no cover
    """The critical points ("tasks") of row ``i`` (batch arrays as in :func:`segment_clearances_at`); returns their
    number.

    ``mode`` 0 (``segments``): per obstacle, the arm's closest point; 1 (``joints_and_midpoints``): per obstacle,
    the closest of the report's checked points (base and joints, end-effector, link midpoints); 2
    (``every_link``): per link and obstacle, task ``t = link * K + k``. Writes per task its link ``clink``,
    obstacle ``tk``, fraction ``cs``, clearance ``cclr`` (``+inf`` inactive), point ``cpt`` and unit normal
    ``cnorm`` from the obstacle to the point (the link's left normal where the point sits on the centre)."""
    n = pos.shape[1] - 1
    k_obs = centers.shape[1]
    every = mode == 2.0
    n_tasks = n * k_obs if every else k_obs
    for t in range(n_tasks):
        if every:
            link = t // k_obs
            k = t - link * k_obs
            clink[t] = link
            cs[t] = s_all[link, k]
        elif mode == 0.0:
            k = t
            best = 0
            best_value = lclr[i, 0, k]
            for link in range(1, n):
                if lclr[i, link, k] < best_value:
                    best_value = lclr[i, link, k]
                    best = link
            clink[t] = best
            cs[t] = s_all[best, k]
        else:
            k = t
            best_link = 0
            best_s = 0.0
            best_gap = np.inf
            first = True
            for pt in range(2 * n + 1):
                link, s = report_point(pt, n)
                stx = pos[i, link, 0]
                sty = pos[i, link, 1]
                gx = stx + s * (pos[i, link + 1, 0] - stx) - centers[i, k, 0]
                gy = sty + s * (pos[i, link + 1, 1] - sty) - centers[i, k, 1]
                gap = math.sqrt(gx * gx + gy * gy)
                if first or gap < best_gap:
                    best_gap = gap
                    best_link = link
                    best_s = s
                    first = False
            clink[t] = best_link
            cs[t] = best_s
        tk[t] = k
        link = clink[t]
        stx = pos[i, link, 0]
        sty = pos[i, link, 1]
        dx = pos[i, link + 1, 0] - stx
        dy = pos[i, link + 1, 1] - sty
        px = stx + cs[t] * dx
        py = sty + cs[t] * dy
        cpt[t, 0] = px
        cpt[t, 1] = py
        awx = px - centers[i, k, 0]
        awy = py - centers[i, k, 1]
        gap = math.sqrt(awx * awx + awy * awy)
        if gap > 1e-9:
            den = max(gap, 1e-9)
            cnorm[t, 0] = awx / den
            cnorm[t, 1] = awy / den
        else:
            fnorm = math.sqrt(dy * dy + dx * dx)
            cnorm[t, 0] = -dy / fnorm
            cnorm[t, 1] = dx / fnorm
        if every:
            cclr[t] = lclr[i, link, k]
        else:
            cclr[t] = gap - radii[i, k] if active[i, k] else np.inf
    return n_tasks


@_row
def priorities(cclr, n_tasks, p, wts, prio):  # pragma: no cover - compiled
    """Row weights ``wts`` (fading in [0, 1]) and priorities ``λ_k`` (``prio``) of eq. 8: the smooth cosine in
    clearance, or the report's constant ``α`` inside the influence distance. Returns ``(any_near, most_critical,
    λ = max_k λ_k)``."""
    dm = p[C_SAFETY]
    di = p[C_INFLUENCE]
    smooth = p[C_LAMBDA_MODE] == 0.0
    any_near = False
    most_critical = 0
    lam = 0.0
    for k in range(n_tasks):
        if smooth:
            wk = smooth_lambda(cclr[k], dm, di)
            wts[k] = wk
            prio[k] = wk
        else:
            wk = 1.0 if cclr[k] <= di else 0.0
            wts[k] = wk
            prio[k] = p[C_ALPHA] * wk
        if wk > 0.0:
            any_near = True
        if k == 0 or cclr[k] < cclr[most_critical]:
            most_critical = k
        if k == 0 or prio[k] > lam:
            lam = prio[k]
    return any_near, most_critical, lam


@_row
def avoiding_speed(cclr, cnorm, tk, wts, n_tasks, vel, i, has_vel, p, speed):  # pragma: no cover - compiled
    """Speed ``v`` the critical points must move away at: the report's constant step, or the velocity damper
    ``min(k (d_m − d), v_max)``; plus a moving obstacle's approach speed along the normal (it must be out-run)."""
    dm = p[C_SAFETY]
    for k in range(n_tasks):
        if p[C_SPEED_MODE] != 0.0:
            v = p[C_AVOID_SPEED]
        else:
            v = min(p[C_AVOID_GAIN] * (dm - cclr[k]), p[C_MAX_AVOID])  # NaN only where cclr = inf: zeroed below
        if p[C_FEEDFORWARD] != 0.0 and has_vel:
            approach = vel[i, tk[k], 0] * cnorm[k, 0] + vel[i, tk[k], 1] * cnorm[k, 1]
            v = v + wts[k] * max(approach, 0.0)
        speed[k] = v if math.isfinite(cclr[k]) else 0.0


@_row
def point_jacobians(pos, i, clink, cs, n_tasks, pj):  # pragma: no cover - compiled
    """Position Jacobian ``pj (tasks, 2, n)`` of each critical point of row ``i``: joint ``j <= link`` moves it at
    ``perp(p − p_j)``."""
    n = pos.shape[1] - 1
    for k in range(n_tasks):
        link = clink[k]
        stx = pos[i, link, 0]
        sty = pos[i, link, 1]
        px = stx + cs[k] * (pos[i, link + 1, 0] - stx)
        py = sty + cs[k] * (pos[i, link + 1, 1] - sty)
        for j in range(n):
            if j <= link:
                pj[k, 0, j] = -(py - pos[i, j, 1])
                pj[k, 1, j] = px - pos[i, j, 0]
            else:
                pj[k, 0, j] = 0.0
                pj[k, 1, j] = 0.0


@_row
def combine(step0, step1, je, jep, eev, pj, cnorm, speed, wts, prio, lam, n_tasks, p, out, i,
            pv, tj, wj, rhs, target, rw, av, rmat, wp, rp, proj, lu, svd_w, svd_q):  # pragma: no cover
    """The joint velocity ``out[i] (n,)`` of the two prioritized tasks.

    Avoid first (eq. 8): ``q̇ = J_A⁺ ẋ_A + (I − λ J_A⁺ J_A) J_e⁺ ẋ_e`` (``projected``) or the best end-effector
    tracking the avoiding task's null space leaves, ``(J_e N)⁺`` (``optimal``); end-effector first (eq. 6):
    ``q̇ = J_e⁺ ẋ_e + (I − J_e⁺ J_e) J_A⁺ ẋ_A``. ``J_A`` has one row per task (``normal``: ``n̂ᵀ J_p``) or two
    (``full``), each weighted by its ``wts`` so that far obstacles fade out. Unilateral targets close ``λ`` of the
    shortfall of the end-effector motion alone, ``t = u + λ (v − u)₊``: continuous at the zone edge."""
    n = je.shape[1]
    damping = p[C_DAMPING]
    full = p[C_AVOID_TASK] != 0.0
    m = 2 * n_tasks if full else n_tasks
    for k in range(n_tasks):
        if full:
            for j in range(n):
                tj[2 * k, j] = pj[k, 0, j]
                tj[2 * k + 1, j] = pj[k, 1, j]
            rw[2 * k] = wts[k]
            rw[2 * k + 1] = wts[k]
        else:
            for j in range(n):
                tj[k, j] = cnorm[k, 0] * pj[k, 0, j] + cnorm[k, 1] * pj[k, 1, j]
            rw[k] = wts[k]
    ee_first = p[C_PRIORITY] != 0.0
    if p[C_UNILATERAL] != 0.0:
        for k in range(n_tasks):
            for d in range(2):
                acc = 0.0
                for j in range(n):
                    acc += pj[k, d, j] * eev[j]
                pv[k, d] = acc
            normal_speed = pv[k, 0] * cnorm[k, 0] + pv[k, 1] * cnorm[k, 1]
            boost = prio[k] * max(speed[k] - normal_speed, 0.0)
            if ee_first:  # eq. 6 acts on top of the end-effector motion: only the shortfall
                if full:
                    target[2 * k] = boost * cnorm[k, 0]
                    target[2 * k + 1] = boost * cnorm[k, 1]
                else:
                    target[k] = boost
            elif full:
                target[2 * k] = pv[k, 0] + boost * cnorm[k, 0]
                target[2 * k + 1] = pv[k, 1] + boost * cnorm[k, 1]
            else:
                target[k] = normal_speed + boost
        projector_weight = 1.0
    else:
        # An equality task only pushes: the damper's negative part (allowed approach) is dropped.
        for k in range(n_tasks):
            push = max(speed[k], 0.0)
            if full:
                target[2 * k] = push * cnorm[k, 0]
                target[2 * k + 1] = push * cnorm[k, 1]
            else:
                target[k] = push
        projector_weight = lam
    for r in range(m):
        for j in range(n):
            wj[r, j] = rw[r] * tj[r, j]
    damped_pseudo_inverse(wj, m, n, damping, wp, lu, rhs, svd_w, svd_q)
    for j in range(n):
        acc = 0.0
        for r in range(m):
            acc += wp[j, r] * (rw[r] * target[r])
        av[j] = acc
    # One exit (no early return): an inlined function's extra exits keep numba from pruning the reference
    # counts of its array arguments, tens of ns per row.
    if ee_first:
        for ra in range(n):
            acc = 0.0
            for cb in range(n):
                x = jep[ra, 0] * je[0, cb] + jep[ra, 1] * je[1, cb]
                pab = (1.0 - x) if ra == cb else (0.0 - x)
                acc += pab * av[cb]
            out[i, ra] = eev[ra] + acc
    else:
        for ra in range(n):
            for cb in range(n):
                x = 0.0
                for r in range(m):
                    x += wp[ra, r] * wj[r, cb]
                x = projector_weight * x
                proj[ra, cb] = (1.0 - x) if ra == cb else (0.0 - x)
        if p[C_EE_NULL] == 0.0:
            for ra in range(n):
                acc = 0.0
                for cb in range(n):
                    acc += proj[ra, cb] * eev[cb]
                out[i, ra] = av[ra] + acc
        else:
            for r in range(2):
                for cb in range(n):
                    acc = 0.0
                    for ra in range(n):
                        acc += je[r, ra] * proj[ra, cb]
                    rmat[r, cb] = acc
            res0 = 0.0
            res1 = 0.0
            for j in range(n):
                res0 += je[0, j] * av[j]
                res1 += je[1, j] * av[j]
            res0 = step0 - res0
            res1 = step1 - res1
            damped_pseudo_inverse(rmat, rmat.shape[0], n, damping, rp, lu, rhs, svd_w, svd_q)
            for j in range(n):
                out[i, j] = av[j] + (rp[j, 0] * res0 + rp[j, 1] * res1)


@_row
def limit_joint_speed(jv, i, max_joint_speed):  # pragma: no cover - compiled
    """Scale row ``i`` of ``jv (N, n)`` so that ``max |q̇_j| <= max_joint_speed``, keeping its direction (``inf``:
    no limit)."""
    if math.isfinite(max_joint_speed):
        n = jv.shape[1]
        peak = 0.0
        for j in range(n):
            mag = abs(jv[i, j])
            if j == 0 or mag > peak:
                peak = mag
        factor = min(1.0, max_joint_speed / max(peak, 1e-300))
        for j in range(n):
            jv[i, j] = jv[i, j] * factor


@_row
def controller_rows(rows, pos, goal, centers, radii, vel, has_vel, active, p,
                    jv, lam, cobs, clink_out, crit_pt, crit_dir, lclr):  # pragma: no cover - compiled
    """``NullSpaceController`` for the batch rows ``rows``: joint velocity ``jv (N, n)`` (after the joint-speed
    limit), ``λ`` (``lam``), the critical obstacle ``cobs`` and link ``clink_out``, the most critical point
    ``crit_pt (N, 2)`` and its avoiding direction ``crit_dir (N, 2)``, link clearances ``lclr (N, n, K)``
    (λ = 0, -1, -1 and the end-effector when nothing is near).

    The row loop lives here, the buffers bound once before it: every array a row function receives costs an
    atomic reference-count increment and decrement per call, so per row only the row's own views are taken."""
    n = pos.shape[1] - 1
    work = controller_workspace(n, centers.shape[1], p[C_CHECKED] == 2.0)
    (clink, tk, cs, cclr, wts, prio, speed, cpt, cnorm, pj, eev, je, jep, lu, svd_w, svd_q, s_all, pv, tj, wj, rhs,
     target, rw, av, rmat, wp, rp, proj) = borrowed(work)
    (rows, pos, goal, centers, radii, vel, active, p, jv, lam, cobs, clink_out, crit_pt, crit_dir,
     lclr) = borrowed((rows, pos, goal, centers, radii, vel, active, p, jv, lam, cobs, clink_out, crit_pt, crit_dir,
                       lclr))
    damping = p[C_DAMPING]
    for e in range(rows.shape[0]):
        i = rows[e]
        # (Two rows never take the LU path: its right-hand side buffer, here ``lu``, is not used.)
        step0, step1 = end_effector_motion(pos, goal, i, p[C_EE_SPEED], p[C_EE_WAYPOINTS], damping, je, jep, eev,
                                           lu, lu, svd_w, svd_q)
        segment_clearances_at(pos, centers, radii, active, i, s_all, lclr)
        n_tasks = critical_points(pos, centers, radii, active, i, p[C_CHECKED], s_all, lclr, clink, tk, cs, cclr,
                                  cpt, cnorm)
        any_near, most_critical, row_lam = priorities(cclr, n_tasks, p, wts, prio)
        if any_near:
            avoiding_speed(cclr, cnorm, tk, wts, n_tasks, vel, i, has_vel, p, speed)
            point_jacobians(pos, i, clink, cs, n_tasks, pj)
            combine(step0, step1, je, jep, eev, pj, cnorm, speed, wts, prio, row_lam, n_tasks, p, jv, i, pv, tj, wj,
                    rhs, target, rw, av, rmat, wp, rp, proj, lu, svd_w, svd_q)
        else:
            for j in range(n):
                jv[i, j] = eev[j]
        limit_joint_speed(jv, i, p[C_MAX_JOINT_SPEED])
        if any_near:
            crit_pt[i, 0] = cpt[most_critical, 0]
            crit_pt[i, 1] = cpt[most_critical, 1]
            crit_dir[i, 0] = cnorm[most_critical, 0]
            crit_dir[i, 1] = cnorm[most_critical, 1]
            lam[i] = row_lam
            cobs[i] = tk[most_critical]
            clink_out[i] = clink[most_critical]
        else:
            crit_pt[i, 0] = pos[i, n, 0]
            crit_pt[i, 1] = pos[i, n, 1]
            crit_dir[i, 0] = 0.0
            crit_dir[i, 1] = 0.0
            lam[i] = 0.0
            cobs[i] = -1
            clink_out[i] = -1
    keep_alive(work)  # the buffers' owners, until the borrowed views are done with


@_jit
def controller_batch(pos, goal, centers, radii, vel, has_vel, active, p,
                     jv, lam, cobs, clink, cpt, adir, lclr):  # pragma: no cover - compiled
    """:func:`controller_rows` over a batch: ``pos (N, n + 1, 2)``, ``goal (N, 2)``, ``centers/vel (N, K, 2)``,
    ``radii/active (N, K)`` into the ``ControllerOutput`` fields."""
    controller_rows(np.arange(pos.shape[0]), pos, goal, centers, radii, vel, has_vel, active, p, jv, lam, cobs,
                    clink, cpt, adir, lclr)


@_jit
def critical_points_batch(pos, centers, radii, active, mode, link, s, point, clearance, normal, lclr):  # pragma: no cover
    """:func:`critical_points` over a batch (``(N, tasks)`` outputs) and the ``(N, n, K)`` link clearances."""
    n = pos.shape[1] - 1
    k_obs = centers.shape[1]
    s_all = np.empty((n, k_obs))
    obstacle = np.empty(link.shape[1], dtype=np.int64)
    for i in range(pos.shape[0]):
        segment_clearances_at(pos, centers, radii, active, i, s_all, lclr)
        critical_points(pos, centers, radii, active, i, mode, s_all, lclr, link[i], obstacle, s[i], clearance[i],
                        point[i], normal[i])


# ----------------------------------------------------------------------------------------------------------
# Obstacles, collision rules, gates, reward, observation
# ----------------------------------------------------------------------------------------------------------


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
def advance_obstacles_batch(centers, velocities, radii, half_width, keepout, new_centers, new_velocities):  # pragma: no cover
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
            gx = pos[i, link, 0] + s * (pos[i, link + 1, 0] - pos[i, link, 0]) - cx
            gy = pos[i, link, 1] + s * (pos[i, link + 1, 1] - pos[i, link, 1]) - cy
            low = min(low, math.sqrt(gx * gx + gy * gy) - radii[i, k])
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
                low = min(low, _segment_gap(pos, link, centers[i, k, 0] + velocities[i, k, 0],
                                            centers[i, k, 1] + velocities[i, k, 1]) - radii[i, k])
    return low


@_row
def _segment_gap(pos, link, cx, cy):  # pragma: no cover - compiled
    sx = pos[link, 0]
    sy = pos[link, 1]
    dx = pos[link + 1, 0] - sx
    dy = pos[link + 1, 1] - sy
    offx = cx - sx
    offy = cy - sy
    s = min(max((offx * dx + offy * dy) / (dx * dx + dy * dy), 0.0), 1.0)
    gx = offx - s * dx
    gy = offy - s * dy
    return math.sqrt(gx * gx + gy * gy)


@_row
def reward_terms(w, d_prev, distance, reached, hit, action_sq_mean, elapsed, change_sq_mean, link_low,
                 proximity_margin, out):  # pragma: no cover - compiled
    """The reward terms of one step into ``out`` (ordered as :data:`REWARD_TERMS`); returns their sum.

    | term | formula |
    |---|---|
    | progress | ``w · (previous goal distance − goal distance)`` |
    | success | ``+w`` on the step the goal is reached |
    | collision | ``−w`` on every step the arm intersects an obstacle |
    | action | ``−w · mean(a²)`` |
    | smoothness | ``−w · mean((c_t − c_{t−1})²)`` from the second step |
    | proximity | ``−w · Σ_links max(0, 1 − clearance / margin)`` |
    """
    out[R_PROGRESS] = w[R_PROGRESS] * (d_prev - distance)
    out[R_SUCCESS] = w[R_SUCCESS] * (1.0 if reached else 0.0)
    out[R_COLLISION] = -w[R_COLLISION] * (1.0 if hit else 0.0)
    out[R_ACTION] = -w[R_ACTION] * action_sq_mean
    out[R_SMOOTHNESS] = -w[R_SMOOTHNESS] * change_sq_mean if elapsed > 1 else 0.0
    if w[R_PROXIMITY] != 0.0:
        cost = 0.0
        for j in range(link_low.shape[0]):
            cost += max(0.0, 1.0 - link_low[j] / proximity_margin)
        out[R_PROXIMITY] = -w[R_PROXIMITY] * cost
    else:
        out[R_PROXIMITY] = 0.0
    total = out[0]
    for t in range(1, out.shape[0]):
        total = total + out[t]
    return total


@_row
def link_features_row(q, pos, centers, velocities, radii, active, lengths, command, max_joint_speed, clip_value,
                      s_all, lclr, next_pos, out):  # pragma: no cover - compiled
    """For each link ``i`` and its nearest active obstacle, ``out (n, n + 2)``: ``∂d_i/∂c_j`` (``max_joint_speed ·
    n̂ᵀ J_p``), the clearance's rate from the obstacle's motion (``−n̂ · v``), and the clearance one step ahead
    under the normalized controller ``command`` (obstacle moving on); zeros and ``clip_value`` beyond
    ``clip_value``."""
    n = q.shape[0]
    k_obs = centers.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
        out[i, n] = 0.0
        out[i, n + 1] = clip_value
    if k_obs > 0:  # one exit, as in combine
        segment_clearances(pos, centers, radii, active, s_all, lclr)
        qn = np.empty(n)
        for j in range(n):
            qn[j] = q[j] + max_joint_speed * command[j]
        joint_positions(qn, lengths, next_pos)
        for link in range(n):
            k = 0
            for kk in range(1, k_obs):
                if lclr[link, kk] < lclr[link, k]:
                    k = kk
            clearance = lclr[link, k]
            if not clearance < clip_value:
                continue
            sx = pos[link, 0]
            sy = pos[link, 1]
            dx = pos[link + 1, 0] - sx
            dy = pos[link + 1, 1] - sy
            px = sx + s_all[link, k] * dx
            py = sy + s_all[link, k] * dy
            awx = px - centers[k, 0]
            awy = py - centers[k, 1]
            gap = math.sqrt(awx * awx + awy * awy)
            if gap > 1e-9:
                nx = awx / max(gap, 1e-9)
                ny = awy / max(gap, 1e-9)
            else:
                fnorm = math.sqrt(dy * dy + dx * dx)
                nx = -dy / fnorm
                ny = dx / fnorm
            for j in range(link + 1):
                out[link, j] = (nx * -(py - pos[j, 1]) + ny * (px - pos[j, 0])) * max_joint_speed
            out[link, n] = -(nx * velocities[k, 0] + ny * velocities[k, 1])
            ahead = _segment_gap(next_pos, link, centers[k, 0] + velocities[k, 0], centers[k, 1] + velocities[k, 1])
            out[link, n + 1] = min(ahead - radii[k] if active[k] else np.inf, clip_value)


@_row
def obstacle_sides_row(pos, goal, centers, active, reach, out):  # pragma: no cover - compiled
    """Which way round each obstacle, into ``out (1 + 3 K,)``: first the goal's bearing about the base relative to
    the end-effector's (``wrap(θ_goal − θ_ee) / π``: > 0 means turning counter-clockwise is the shorter way), then
    per slot the obstacle's bearing ``wrap(θ_c − θ_ee) / π``, its signed offset from the base–goal line
    (``ĝ × (c − base) / R``: > 0 left of the line), and its signed offset from the arm's nearest link
    (``û × (c − p) / R``, ``û`` the link's direction, ``p`` the link's point nearest the centre: > 0 on the
    link's left); zeros for an empty slot. Bearings are angles about the base (``pos[0]``)."""
    n = pos.shape[0] - 1
    k_obs = centers.shape[0]
    bx = pos[0, 0]
    by = pos[0, 1]
    theta_e = math.atan2(pos[n, 1] - by, pos[n, 0] - bx)
    gx = goal[0] - bx
    gy = goal[1] - by
    out[0] = wrap_angle(math.atan2(gy, gx) - theta_e) / math.pi
    gnorm = math.sqrt(gx * gx + gy * gy)
    ux = gx / gnorm if gnorm > 1e-9 else 1.0
    uy = gy / gnorm if gnorm > 1e-9 else 0.0
    for k in range(k_obs):
        o = 1 + 3 * k
        out[o] = 0.0
        out[o + 1] = 0.0
        out[o + 2] = 0.0
        if active[k]:
            cx = centers[k, 0] - bx
            cy = centers[k, 1] - by
            out[o] = wrap_angle(math.atan2(cy, cx) - theta_e) / math.pi
            out[o + 1] = (ux * cy - uy * cx) / reach
            best = np.inf
            side = 0.0
            for link in range(n):
                ax = pos[link, 0]
                ay = pos[link, 1]
                dx = pos[link + 1, 0] - ax
                dy = pos[link + 1, 1] - ay
                length_sq = dx * dx + dy * dy
                s = ((centers[k, 0] - ax) * dx + (centers[k, 1] - ay) * dy) / max(length_sq, 1e-18)
                s = min(max(s, 0.0), 1.0)
                wx = centers[k, 0] - (ax + s * dx)
                wy = centers[k, 1] - (ay + s * dy)
                gap = math.sqrt(wx * wx + wy * wy)
                if gap < best:
                    best = gap
                    side = (dx * wy - dy * wx) / max(math.sqrt(length_sq), 1e-9) / reach
            out[o + 2] = side


@_row
def observe_rows(rows, q, pos, goal, centers, velocities, radii, active, lclr, jv, t, lengths, low, high,
                 out):  # pragma: no cover - compiled
    """The observation of the batch rows ``rows`` into ``out (N, D)`` float32, clipped into ``[low, high]`` in
    float64 (layout: the env's docstring): joints' cos/sin, end-effector, goal and their offset over the reach;
    per obstacle slot its offset, velocity, radius, activity; per link its clearance (clipped); residual mode: the
    controller's command; with link features: :func:`link_features_row`; with obstacle side features:
    :func:`obstacle_sides_row`. (The row loop lives here, as in :func:`controller_rows`.)"""
    n = q.shape[1]
    k_obs = centers.shape[1]
    reach = t[T_REACH]
    mjs = t[T_MAX_JOINT_SPEED]
    clip_value = t[T_CLEARANCE_CLIP]
    row = np.empty(low.shape[0])
    features = np.empty((n, n + 2))
    s_all = np.empty((n, k_obs))
    lclr2 = np.empty((n, k_obs))
    next_pos = np.empty((n + 1, 2))
    command = np.empty(n)
    sides = np.empty(1 + 3 * k_obs)
    for e in range(rows.shape[0]):
        i = rows[e]
        ex = pos[i, n, 0]
        ey = pos[i, n, 1]
        for j in range(n):
            row[j] = math.cos(q[i, j])
            row[n + j] = math.sin(q[i, j])
        o = 2 * n
        row[o] = ex / reach
        row[o + 1] = ey / reach
        row[o + 2] = goal[i, 0] / reach
        row[o + 3] = goal[i, 1] / reach
        row[o + 4] = (goal[i, 0] - ex) / reach
        row[o + 5] = (goal[i, 1] - ey) / reach
        o += 6
        for k in range(k_obs):
            if active[i, k]:
                row[o] = (centers[i, k, 0] - ex) / reach
                row[o + 1] = (centers[i, k, 1] - ey) / reach
                row[o + 2] = velocities[i, k, 0]
                row[o + 3] = velocities[i, k, 1]
                row[o + 4] = radii[i, k]
                row[o + 5] = 1.0
            else:
                for f in range(6):
                    row[o + f] = 0.0
            o += 6
        for j in range(n):
            low_j = np.inf
            for k in range(k_obs):
                if lclr[i, j, k] < low_j:
                    low_j = lclr[i, j, k]
            row[o + j] = min(low_j, clip_value)
        o += n
        if t[T_ACTION_MODE] == ACTION_RESIDUAL:
            for j in range(n):
                row[o + j] = min(max(jv[i, j] / mjs, -1.0), 1.0)
            o += n
        if t[T_LINK_FEATURES] != 0.0:
            for j in range(n):
                command[j] = min(max(jv[i, j] / mjs, -1.0), 1.0)
            link_features_row(q[i], pos[i], centers[i], velocities[i], radii[i], active[i], lengths, command, mjs,
                              clip_value, s_all, lclr2, next_pos, features)
            for a in range(n):
                for f in range(n + 2):
                    row[o] = features[a, f]
                    o += 1
        if t[T_SIDE_FEATURES] != 0.0:
            obstacle_sides_row(pos[i], goal[i], centers[i], active[i], reach, sides)
            for f in range(sides.shape[0]):
                row[o + f] = sides[f]
            o += sides.shape[0]
        for f in range(out.shape[1]):
            out[i, f] = np.float32(min(max(row[f], low[f]), high[f]))


# ----------------------------------------------------------------------------------------------------------
# The task: load, step and observe, one pass over the rows
# ----------------------------------------------------------------------------------------------------------


@_jit
def task_update(load, rows, q0, goal0, centers0, velocities0, radii0, counts, action,
                goal, radii, active, keepout, lengths, p, t, w, low, high,
                old_pos, old_joints, old_floats, old_ints, old_moved, old_bools,
                pos, joints, floats, ints, points, lclr, moved, bools, obs):  # pragma: no cover - compiled
    """``BatchedTask``'s load or step, observation included, over the state packs.

    ``load=True``: rows ``rows`` start the instances ``q0 (R, n)``, ``goal0 (R, 2)``, ``centers0/velocities0
    (R, K, 2)``, ``radii0 (R, K)`` with ``counts (R,)`` obstacles each, written in place (the ``old_*`` packs are
    the new ones; ``goal``, ``radii``, ``active``, ``keepout`` are written too). ``load=False``: every row steps
    from the ``old_*`` packs into the new ones, except the rows ``rows``, which start their instances as a load
    does (the vector env's autoreset in the same pass; their action is ignored, their reward terms, reward, cost and
    step flags are 0). Packs (rows named by the ``J_*``, ``F_*``, ``I_*``, ``B_*``
    constants): ``pos (N, n + 1, 2)``, ``joints (4, N, n)``, ``floats (N_FLOAT_ROWS, N)``, ``ints (4, N)``,
    ``points = (critical_point, avoid_direction)``, ``lclr (N, n, K)``, ``moved = (centers, velocities)``,
    ``bools (5, N)``, ``obs (N, D)`` float32."""
    n = old_joints.shape[2]
    k_obs = radii.shape[1]
    mode = t[T_ACTION_MODE]
    mjs = t[T_MAX_JOINT_SPEED]
    wrap = t[T_WRAP] != 0.0
    report_rule = t[T_COLLISION_RULE] != 0.0
    has_vel = k_obs >= 0  # a run-time True: one compiled specialization of controller_rows for both callers
    n_rows = rows.shape[0] if load else goal.shape[0]
    # Work buffers; then every array the row loops touch as borrowed views (see ``borrowed``).
    work = (np.empty(n), np.empty((n + 1, 2)), np.empty(n), np.empty(len(REWARD_TERMS)), np.zeros(n_rows),
            np.arange(n_rows), np.full(0 if load else n_rows, -1))
    next_q, next_pos, link_low, terms, action_sq, steps, source = borrowed(work)
    (rows, q0, goal0, centers0, velocities0, radii0, counts, action, goal, radii, active, keepout, lengths, t, w,
     low, high, old_pos, old_joints, old_floats, old_ints, old_moved, old_bools, pos, joints, floats, ints, points,
     lclr, moved, bools, obs) = borrowed((rows, q0, goal0, centers0, velocities0, radii0, counts, action, goal, radii,
                                         active, keepout, lengths, t, w, low, high, old_pos, old_joints, old_floats,
                                         old_ints, old_moved, old_bools, pos, joints, floats, ints, points, lclr,
                                         moved, bools, obs))
    index = rows if load else steps
    if not load:
        for e in range(rows.shape[0]):
            source[rows[e]] = e  # the instance a row starts instead of stepping
    q = old_joints[J_Q]
    prev_jv = old_joints[J_JOINT_VELOCITY]
    centers = old_moved[0]
    velocities = old_moved[1]
    new_q = joints[J_Q]
    new_c = moved[0]
    new_v = moved[1]
    for e in range(n_rows):
        i = rows[e] if load else e
        src = e if load else source[e]
        if src >= 0:
            for j in range(n):
                new_q[i, j] = wrap_angle(q0[src, j]) if wrap else q0[src, j]
            goal[i, 0] = goal0[src, 0]
            goal[i, 1] = goal0[src, 1]
            for k in range(k_obs):
                inside = k < counts[src]
                new_c[i, k, 0] = centers0[src, k, 0] if inside else 0.0
                new_c[i, k, 1] = centers0[src, k, 1] if inside else 0.0
                new_v[i, k, 0] = velocities0[src, k, 0] if inside else 0.0
                new_v[i, k, 1] = velocities0[src, k, 1] if inside else 0.0
                radii[i, k] = radii0[src, k] if inside else 0.0
                active[i, k] = inside
                # Never larger than the start distance, so that no obstacle jumps at its first step.
                cx = new_c[i, k, 0]
                cy = new_c[i, k, 1]
                limit = min(radii[i, k] + t[T_BASE_KEEPOUT], math.sqrt(cx * cx + cy * cy))
                keepout[i, k] = limit if (inside and t[T_BASE_KEEPOUT] > 0) else 0.0
        else:
            # The residual gate, on the present state: the agent changes the command only where it opens.
            gate = 1.0
            if mode == ACTION_RESIDUAL and t[T_GATE] == 1.0:
                gate = min(max(old_floats[F_LAMBDA, i], 0.0), 1.0)
            elif mode == ACTION_RESIDUAL and t[T_GATE] == 2.0:
                ahead = look_ahead_clearance(q, prev_jv, centers, velocities, radii, active, i, lengths, mjs,
                                             next_q, next_pos)
                gate = smooth_lambda(ahead, t[T_GATE_LOW], t[T_GATE_HIGH])
            act_sq = 0.0
            for j in range(n):
                a = min(max(action[i, j], -1.0), 1.0)
                if gate != 1.0:
                    a = min(max(a * gate, -1.0), 1.0)
                c = min(max(prev_jv[i, j] / mjs, -1.0), 1.0)
                joints[J_CONTROLLER_ACTION, i, j] = c
                if mode == ACTION_RESIDUAL:
                    cmd = min(max(c + t[T_RESIDUAL_SCALE] * a, -1.0), 1.0)
                elif mode == ACTION_CONTROLLER:
                    cmd = prev_jv[i, j]
                else:
                    cmd = a
                joints[J_COMMAND, i, j] = cmd
                stepped = q[i, j] + (cmd if mode == ACTION_CONTROLLER else mjs * cmd)
                new_q[i, j] = wrap_angle(stepped) if wrap else stepped
                act_sq = a * a if j == 0 else act_sq + a * a
            action_sq[e] = act_sq
            for k in range(k_obs):
                mx, my, vx, vy = advance_obstacle(centers[i, k, 0], centers[i, k, 1], velocities[i, k, 0],
                                                  velocities[i, k, 1], radii[i, k] if active[i, k] else 0.0,
                                                  t[T_HALF_WIDTH], keepout[i, k])
                new_c[i, k, 0] = mx
                new_c[i, k, 1] = my
                new_v[i, k, 0] = vx
                new_v[i, k, 1] = vy
        # The new state's joint positions and goal distance.
        joint_positions_at(new_q, i, lengths, pos)
        gx = pos[i, n, 0] - goal[i, 0]
        gy = pos[i, n, 1] - goal[i, 1]
        floats[F_GOAL_DISTANCE, i] = math.sqrt(gx * gx + gy * gy)
    # The controller and the clearances of the new state (one call: its buffers bound once, not per row).
    controller_rows(index, pos, goal, new_c, radii, new_v, has_vel, active, p, joints[J_JOINT_VELOCITY],
                    floats[F_LAMBDA], ints[I_CRITICAL_OBSTACLE], ints[I_CRITICAL_LINK], points[0], points[1], lclr)
    for e in range(n_rows):
        i = index[e]
        distance = floats[F_GOAL_DISTANCE, i]
        low_all = np.inf
        for j in range(n):
            low_j = np.inf
            for k in range(k_obs):
                if lclr[i, j, k] < low_j:
                    low_j = lclr[i, j, k]
            link_low[j] = low_j
            if low_j < low_all:
                low_all = low_j
        if report_rule:
            hit, low_all = report_points_clearance(pos, new_c, radii, active, i, t[T_REPORT_DISTANCE])
        else:
            hit = low_all < 0
        got = distance < t[T_TOLERANCE]
        floats[F_MIN_CLEARANCE, i] = low_all
        if load or source[i] >= 0:
            # A start in collision counts: the strict protocol never samples one, a pinned instance may.
            ints[I_ELAPSED, i] = 0
            floats[F_PATH_LENGTH, i] = 0.0
            for j in range(n):
                joints[J_COMMAND, i, j] = 0.0
            floats[F_EPISODE_MIN, i] = low_all
            bools[B_COLLIDED, i] = hit
            ints[I_N_COLLISIONS, i] = 1 if hit else 0
            if not load:  # a start within a step: nothing of a step happened
                for j in range(n):
                    joints[J_CONTROLLER_ACTION, i, j] = 0.0
                for term in range(terms.shape[0]):
                    floats[F_TERMS + term, i] = 0.0
                floats[F_REWARD, i] = 0.0
                floats[F_COST, i] = 0.0
                bools[B_COLLISION, i] = False
                bools[B_REACHED, i] = False
                bools[B_TERMINATED, i] = False
                bools[B_SUCCESS, i] = False
        else:
            elapsed = old_ints[I_ELAPSED, i] + 1
            ints[I_ELAPSED, i] = elapsed
            ints[I_N_COLLISIONS, i] = old_ints[I_N_COLLISIONS, i] + (1 if hit else 0)
            collided = old_bools[B_COLLIDED, i] or hit
            bools[B_COLLIDED, i] = collided
            floats[F_EPISODE_MIN, i] = min(old_floats[F_EPISODE_MIN, i], low_all)
            ddx = pos[i, n, 0] - old_pos[i, n, 0]
            ddy = pos[i, n, 1] - old_pos[i, n, 1]
            floats[F_PATH_LENGTH, i] = old_floats[F_PATH_LENGTH, i] + math.sqrt(ddx * ddx + ddy * ddy)
            ch_sq = 0.0
            for j in range(n):
                ch = joints[J_COMMAND, i, j] - old_joints[J_COMMAND, i, j]
                ch_sq = ch * ch if j == 0 else ch_sq + ch * ch
            reward = reward_terms(w, old_floats[F_GOAL_DISTANCE, i], distance, got, hit, action_sq[e] / n, elapsed,
                                  ch_sq / n, link_low, t[T_PROXIMITY_MARGIN], terms)
            for term in range(terms.shape[0]):
                floats[F_TERMS + term, i] = terms[term]
            floats[F_REWARD, i] = reward
            floats[F_COST, i] = 1.0 if hit else 0.0
            bools[B_COLLISION, i] = hit
            bools[B_REACHED, i] = got
            bools[B_TERMINATED, i] = got or (t[T_TERMINATE] != 0.0 and hit)
            bools[B_SUCCESS, i] = got and not collided
    observe_rows(index, new_q, pos, goal, new_c, new_v, radii, active, lclr, joints[J_JOINT_VELOCITY], t, lengths,
                 low, high, obs)
    keep_alive(work)


@_jit
def look_ahead_batch(q, jv, centers, velocities, radii, active, lengths, max_joint_speed, out):  # pragma: no cover
    """:func:`look_ahead_clearance` over a batch into ``out (N,)``."""
    qn = np.empty(q.shape[1])
    pos = np.empty((q.shape[1] + 1, 2))
    for i in range(q.shape[0]):
        out[i] = look_ahead_clearance(q, jv, centers, velocities, radii, active, i, lengths, max_joint_speed, qn, pos)


@_jit
def link_features_batch(q, pos, centers, velocities, radii, active, lengths, command, max_joint_speed, clip_value,
                        out):  # pragma: no cover - compiled
    """:func:`link_features_row` over a batch into ``out (N, n, n + 2)``."""
    n = q.shape[1]
    s_all = np.empty((n, centers.shape[1]))
    lclr = np.empty((n, centers.shape[1]))
    next_pos = np.empty((n + 1, 2))
    for i in range(q.shape[0]):
        link_features_row(q[i], pos[i], centers[i], velocities[i], radii[i], active[i], lengths, command[i],
                          max_joint_speed, clip_value, s_all, lclr, next_pos, out[i])


# ----------------------------------------------------------------------------------------------------------
# The strict protocol's rejection sampler
# ----------------------------------------------------------------------------------------------------------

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
