"""Numba kernels of the hot path: the controller (:mod:`.controller`) and a whole :class:`~.task.BatchedTask` step.

Why (profiled with pyinstrument on the 2-core machine, loaded; numpy backend):

* single env (``gym.make``, N = 1, ~0.8-1.3 ms a step): almost all of it is numpy *call overhead* on arrays of a few
  elements. ``BatchedTask.step`` 83 % of the env step, of which ``_refresh`` 62 % (``from_positions`` 53 %:
  ``critical_points`` 21 % -- ``take_along_axis``, ``segment_closest_points``, ``np.where`` --,
  ``damped_pseudo_inverse`` 8 %, ``end_effector_step``/``limit_joint_speed``/``smooth_lambda``/``any``/``max``
  ~10 % together; ``joint_positions_batch`` 6 %), ``advance_obstacles`` 15 % (``any``, ``broadcast_to``, ``norm``),
  the reward terms (``mean``, ``clip``) 10 %; ``observe`` 9 %, the info dict 5 %, the Gymnasium wrappers < 1 %.
  About 150 numpy calls a step, 5-10 us each.
* vector env N = 1024 (~10 ms a step without resets): ``from_positions`` 40 % (``critical_points`` 12 %,
  ``null_space_projector``'s batched (N, 6, 6) matmuls 8 %, temporaries), ``joint_positions_batch`` 10 %,
  ``observe`` 11 %; with autoresets ~5 sub-envs a step are re-drawn in Python (``sample_strict_instance``'s
  rejection loop, ~27 % -- scenarios.py, not touched here) and ``load`` re-runs the whole batch's refresh (7 %).
* Table-1 evaluation (5000 episodes, ``damping = 0``): 80 % in ``from_positions``, two thirds of it in
  ``np.linalg.pinv`` (a batched LAPACK SVD of every 2x6 Jacobian, twice a frame).

What is here: one pass over the batch per call, every intermediate in registers or small per-call buffers:

* :func:`controller_batch` -- ``NullSpaceController.from_positions`` for every ``ControllerConfig`` (priority,
  avoid_task, lambda_mode, avoid_speed_mode, unilateral, obstacle_feedforward, checked_points incl.
  ``every_link``, ee_in_null_space); damped pseudo-inverses with the same closed forms as numpy (1 and 2 rows; LU
  with partial pivoting instead of LAPACK's ``solve`` for more rows); ``damping = 0`` by a two-row one-sided Jacobi
  SVD with numpy's ``pinv`` cutoff (``1e-15 * s_max``). What :func:`supports` declines stays with numpy.
* :func:`task_step` -- a whole ``BatchedTask.step``: action clip, residual mix, joint update with angle wrap,
  obstacle motion with wall and base keep-out bounces, joint positions, goal distance, controller, clearances,
  episode counters and the reward terms. :func:`task_refresh`, :func:`task_observe`, :func:`load_row` and
  :func:`load_finish` are ``_refresh``, ``observe`` and ``load``.

Every formula follows the numpy reference's operation order, so results agree to rounding: ~1e-16 typically, the
largest seen ~2e-9 (one row in 9e5 random ones, where two obstacles share a critical point and the chained damped
pseudo-inverses have condition ~1e8); the only differences come from BLAS/LAPACK's summation order in numpy's
matmul/solve/SVD. argmin/argmax keep numpy's first-index tie-breaking. In ``joint_velocity`` mode env trajectories
are bit-identical to numpy's.

Costs (2 cores, shared): ~0.3 us a row far from obstacles, ~0.55 us near one (numpy: ~10 us a row at N = 1024);
per call at N = 1 the dispatch dominates (~4 us of numba argument handling, ~3 us of work), and ``task_step``
returns its ~30 arrays as rows of 8 preallocated packs (a boxed numba array costs ~1 us, a numpy view ~0.2 us).
Cold compile of everything the envs and the evaluation use: ~22 s (then cached in ``__pycache__``, ~0.3 s to
load); arguments are kept to one type signature per kernel (C-contiguous float64, run-time booleans) so that each
compiles once.

Backend switch: ``REDUNDANT_AVOID_BACKEND=numpy|numba`` in the environment (default ``numba``; ``numpy`` also when
numba cannot be imported), or :func:`set_backend` / :func:`use_backend` at run time. ``BatchedTask`` and
``NullSpaceController`` read it at every call (a ``BatchedTask`` may also pin its own ``backend`` attribute).

Parallelism: :data:`PARALLEL_THRESHOLD` (``REDUNDANT_AVOID_PARALLEL_THRESHOLD``, default: off) is the batch size
from which the controller/step kernels run on numba's thread pool (``prange`` over chunks of rows). Measured at
N = 1024 on the shared 2-core machine: 3.4x slower with the OpenMP layer (110k vs 376k env-steps/s), 15 % slower
with workqueue, and 27 s more compile -- hence off (``scripts/bench_env.py --parallel-threshold 512`` to retry).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

try:  # numba is a dependency; the numpy reference still works without it
    from numba import prange

    from ._jit import njit  # numba's njit, with a cache that survives a read-only file system

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

    prange = range

BACKENDS = ("numpy", "numba")


def _initial_backend() -> str:
    name = os.environ.get("REDUNDANT_AVOID_BACKEND", "numba").strip().lower() or "numba"
    if name not in BACKENDS:
        raise ValueError(f"REDUNDANT_AVOID_BACKEND must be one of {BACKENDS}, got {name!r}")
    return name if HAVE_NUMBA else "numpy"


_backend = _initial_backend()


def _int_env(name: str, default: int) -> int:
    try:
        return int(os.environ.get(name, default))
    except ValueError:
        raise ValueError(f"{name} must be an integer, got {os.environ.get(name)!r}") from None


#: Batch size from which the kernels use numba's thread pool (huge = never).
PARALLEL_THRESHOLD = _int_env("REDUNDANT_AVOID_PARALLEL_THRESHOLD", 1 << 62)
#: Rows per chunk of the parallel loop.
PARALLEL_CHUNK = 64


def get_backend() -> str:
    """The active backend, ``"numpy"`` or ``"numba"``."""
    return _backend


def set_backend(name: str) -> None:
    """Select the backend of the hot path for every ``BatchedTask`` and ``NullSpaceController``."""
    global _backend
    if name not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {name!r}")
    if name == "numba" and not HAVE_NUMBA:
        raise RuntimeError("numba is not installed: only the numpy backend is available")
    _backend = name


@contextmanager
def use_backend(name: str) -> Iterator[None]:
    """``with use_backend("numpy"): ...`` runs a block on one backend and restores the previous one."""
    previous = _backend
    set_backend(name)
    try:
        yield
    finally:
        set_backend(previous)


# ----------------------------------------------------------------------------------------------------------
# Controller settings as one float array (one compiled signature for every option combination)
# ----------------------------------------------------------------------------------------------------------

P_PRIORITY, P_AVOID_TASK, P_LAMBDA_MODE, P_ALPHA, P_SPEED_MODE, P_AVOID_SPEED, P_AVOID_GAIN = 0, 1, 2, 3, 4, 5, 6
P_MAX_AVOID, P_FEEDFORWARD, P_UNILATERAL, P_SAFETY, P_INFLUENCE, P_EE_SPEED, P_DAMPING = 7, 8, 9, 10, 11, 12, 13
P_MAX_JOINT_SPEED, P_CHECKED, P_EE_NULL = 14, 15, 16
N_PARAMS = 17

_CODES = {
    "priority": {"avoid_first": 0.0, "ee_first": 1.0},
    "avoid_task": {"normal": 0.0, "full": 1.0},
    "lambda_mode": {"smooth": 0.0, "constant": 1.0},
    "avoid_speed_mode": {"proximity": 0.0, "constant": 1.0},
    "checked_points": {"segments": 0.0, "joints_and_midpoints": 1.0, "every_link": 2.0},
    "ee_in_null_space": {"projected": 0.0, "optimal": 1.0},
}
_PARAMS_CACHE: dict[object, np.ndarray] = {}


def controller_params(config: object) -> np.ndarray:
    """The :class:`~.controller.ControllerConfig` as the kernels' ``(N_PARAMS,)`` float array (cached, read-only)."""
    try:
        return _PARAMS_CACHE[config]
    except (KeyError, TypeError):
        pass
    c = config
    p = np.zeros(N_PARAMS)
    p[P_PRIORITY] = _CODES["priority"][c.priority]  # type: ignore[attr-defined]
    p[P_AVOID_TASK] = _CODES["avoid_task"][c.avoid_task]  # type: ignore[attr-defined]
    p[P_LAMBDA_MODE] = _CODES["lambda_mode"][c.lambda_mode]  # type: ignore[attr-defined]
    p[P_ALPHA] = c.alpha  # type: ignore[attr-defined]
    p[P_SPEED_MODE] = _CODES["avoid_speed_mode"][c.avoid_speed_mode]  # type: ignore[attr-defined]
    p[P_AVOID_SPEED] = c.avoid_speed  # type: ignore[attr-defined]
    p[P_AVOID_GAIN] = c.avoid_gain  # type: ignore[attr-defined]
    p[P_MAX_AVOID] = c.max_avoid_speed  # type: ignore[attr-defined]
    p[P_FEEDFORWARD] = float(bool(c.obstacle_feedforward))  # type: ignore[attr-defined]
    p[P_UNILATERAL] = float(bool(c.unilateral))  # type: ignore[attr-defined]
    p[P_SAFETY] = c.safety_distance  # type: ignore[attr-defined]
    p[P_INFLUENCE] = c.influence_distance  # type: ignore[attr-defined]
    p[P_EE_SPEED] = c.ee_speed  # type: ignore[attr-defined]
    p[P_DAMPING] = c.damping  # type: ignore[attr-defined]
    p[P_MAX_JOINT_SPEED] = c.max_joint_speed  # type: ignore[attr-defined]
    p[P_CHECKED] = _CODES["checked_points"][c.checked_points]  # type: ignore[attr-defined]
    p[P_EE_NULL] = _CODES["ee_in_null_space"][c.ee_in_null_space]  # type: ignore[attr-defined]
    p.setflags(write=False)
    try:
        _PARAMS_CACHE[config] = p
    except TypeError:  # unhashable config: just don't cache
        pass
    return p


def supports(config: object, n_obstacles: int) -> bool:
    """Whether the kernels handle this configuration; the rest stays with numpy (same results, slower).

    Every option value the kernels know (:data:`_CODES`; a value added to ``ControllerConfig`` later falls back to
    numpy until a kernel learns it) with ``damping > 0``. With ``damping = 0`` (exact Moore-Penrose
    pseudo-inverses, numpy's SVD) only up to two task rows (``normal`` with ``K <= 2``, ``full`` with ``K <= 1``,
    not ``every_link``: the report's Table-1 controller is one of them), and not ``ee_in_null_space="optimal"``
    with ``avoid_first``: there ``J_e (I - J_A⁺ J_A)`` is exactly rank one whenever the critical point is the
    end-effector, and whether numpy keeps its rounding-noise second singular value (``~1e-15 s_max``, next to the
    cutoff) decides the command -- no other SVD can reproduce that noise.
    """
    for name, codes in _CODES.items():
        if getattr(config, name, None) not in codes:
            return False
    if float(config.damping) != 0.0:  # type: ignore[attr-defined]
        return True
    if config.ee_in_null_space == "optimal" and config.priority == "avoid_first":  # type: ignore[attr-defined]
        return False
    if config.checked_points == "every_link":  # type: ignore[attr-defined]
        return n_obstacles == 0
    rows = n_obstacles * (2 if config.avoid_task == "full" else 1)  # type: ignore[attr-defined]
    return rows <= 2


_last_config: tuple | None = None  # (config, K, supported, params) of the last controller_output call


def _f64(x: object) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


def controller_output(config: object, positions: np.ndarray, goal: np.ndarray, centers: np.ndarray,
                      radii: np.ndarray, velocities: np.ndarray | None, active: np.ndarray) -> tuple | None:
    """``NullSpaceController.from_positions`` by the kernel, as a tuple of the ``ControllerOutput`` fields; ``None``
    where the numpy path must run (unsupported configuration, shapes that need numpy's broadcasting)."""
    if not HAVE_NUMBA:
        return None
    positions = _f64(positions)
    if positions.ndim != 3 or positions.shape[2] != 2 or positions.shape[1] < 2:
        return None
    n_batch = positions.shape[0]
    goal = _f64(goal)
    centers = _f64(centers)
    radii = _f64(radii)
    active = np.ascontiguousarray(active, dtype=np.bool_)
    if centers.ndim != 3 or centers.shape[0] != n_batch or centers.shape[2] != 2:
        return None
    k_obs = centers.shape[1]
    if goal.shape != (n_batch, 2) or radii.shape != (n_batch, k_obs) or active.shape != (n_batch, k_obs):
        return None
    global _last_config
    cached = _last_config
    if cached is not None and cached[0] is config and cached[1] == k_obs:
        supported, params = cached[2], cached[3]
    else:
        supported = supports(config, k_obs)
        params = controller_params(config) if supported else None
        _last_config = (config, k_obs, supported, params)
    if not supported:
        return None
    if velocities is None:
        vel, has_vel = np.zeros((n_batch, k_obs, 2)), False
    else:
        vel, has_vel = _f64(velocities), True
        if vel.shape != (n_batch, k_obs, 2):
            return None
    n = positions.shape[1] - 1
    out = (np.empty((n_batch, n)), np.empty(n_batch), np.empty(n_batch, dtype=np.int64),
           np.empty(n_batch, dtype=np.int64), np.empty((n_batch, 2)), np.empty((n_batch, 2)),
           np.empty((n_batch, n, k_obs)))
    if n_batch >= PARALLEL_THRESHOLD:
        controller_batch_parallel(positions, goal, centers, radii, vel, has_vel, active, params, *out, PARALLEL_CHUNK)
    else:
        controller_batch(positions, goal, centers, radii, vel, has_vel, active, params, *out)
    return out


# ----------------------------------------------------------------------------------------------------------
# Small linear algebra
# ----------------------------------------------------------------------------------------------------------

_EPS = 2.220446049250313e-16


@njit(cache=True, error_model="numpy")
def _pinv_svd(jac, m, n, out, w, qm):  # pragma: no cover - compiled
    """Moore-Penrose inverse of ``jac[:m, :n]`` (``m <= 2``) into ``out[:n, :m]``, numpy's cutoff ``1e-15 s_max``.

    Two-row one-sided Jacobi: rotate the rows until orthogonal (``jac = Q W``, ``W`` rows ``s_i v_i``), then
    ``J⁺ = Σ_i w_i q_iᵀ / s_i²`` over the kept singular values."""
    if m == 1:
        ss = 0.0
        for j in range(n):
            ss += jac[0, j] * jac[0, j]
        s = math.sqrt(ss)
        if s > 0.0:
            inv = 1.0 / s
            for j in range(n):
                out[j, 0] = (jac[0, j] / s) * inv
        else:
            for j in range(n):
                out[j, 0] = 0.0
        return
    for j in range(n):
        w[0, j] = jac[0, j]
        w[1, j] = jac[1, j]
    qm[0, 0] = 1.0
    qm[0, 1] = 0.0
    qm[1, 0] = 0.0
    qm[1, 1] = 1.0
    for _sweep in range(8):
        alpha = 0.0
        beta = 0.0
        gamma = 0.0
        for j in range(n):
            alpha += w[0, j] * w[0, j]
            beta += w[1, j] * w[1, j]
            gamma += w[0, j] * w[1, j]
        if gamma == 0.0 or abs(gamma) <= _EPS * math.sqrt(alpha) * math.sqrt(beta):
            break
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
            a = w[0, j]
            b = w[1, j]
            w[0, j] = c * a - s * b
            w[1, j] = s * a + c * b
        for r in range(2):
            a = qm[r, 0]
            b = qm[r, 1]
            qm[r, 0] = c * a - s * b
            qm[r, 1] = s * a + c * b
    s0 = 0.0
    s1 = 0.0
    for j in range(n):
        s0 += w[0, j] * w[0, j]
        s1 += w[1, j] * w[1, j]
    s0 = math.sqrt(s0)
    s1 = math.sqrt(s1)
    cutoff = 1e-15 * max(s0, s1)
    inv0 = 1.0 / s0 if s0 > cutoff else 0.0
    inv1 = 1.0 / s1 if s1 > cutoff else 0.0
    for j in range(n):
        v0 = w[0, j] / s0 if s0 > cutoff else 0.0
        v1 = w[1, j] / s1 if s1 > cutoff else 0.0
        for r in range(2):
            out[j, r] = v0 * (inv0 * qm[r, 0]) + v1 * (inv1 * qm[r, 1])


@njit(cache=True, error_model="numpy")
def _pinv(jac, m, n, damping, out, lu, rhs, w, qm):  # pragma: no cover - compiled
    """``damped_pseudo_inverse`` of ``jac[:m, :n]`` into ``out[:n, :m]`` (same closed forms as the numpy code)."""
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
    # (J Jᵀ + μ² I) X = J by LU with partial pivoting (LAPACK gesv's algorithm), J⁺ = Xᵀ.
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
# Per-row pieces
# ----------------------------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def _joint_positions_row(q, lengths, pos, i):  # pragma: no cover - compiled
    """``joint_positions_batch`` for row ``i``: angles ``π/2 + cumsum(q)``, positions ``cumsum`` of the steps."""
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


@njit(cache=True, error_model="numpy")
def _wrap(x):  # pragma: no cover - compiled
    """``np.mod(x + π, 2π) - π`` with numpy's (Python's) floor-modulo semantics."""
    return (x + np.pi) % (2 * np.pi) - np.pi  # numba's float % is Python's: fmod, then shifted into [0, 2π)


@njit(cache=True, error_model="numpy")
def _control_rows(start, stop, pos, goal, centers, radii, vel, has_vel, active, p,
                  jv_out, lam_out, cobs_out, clink_out, cpt_out, adir_out, lclr_out):  # pragma: no cover - compiled
    """``NullSpaceController.from_positions`` for batch rows ``start:stop`` (see the numpy code for the maths).

    The row loop and the work buffers live here (one call per batch, not per row: a call with many array
    arguments costs more than a row; one function rather than two: numba's compile time grows with signatures)."""
    n = pos.shape[1] - 1
    k_obs = centers.shape[1]
    damping = p[P_DAMPING]
    n_tasks = n * k_obs if p[P_CHECKED] == 2.0 else k_obs
    m = max(2 * n_tasks, 2)
    je = np.empty((2, n))
    jep = np.empty((n, 2))
    s_all = np.empty((n, k_obs))
    clink = np.empty(n_tasks, dtype=np.int64)
    tk = np.empty(n_tasks, dtype=np.int64)
    tv = np.empty((6, n_tasks))  # per task: s, clearance, weight, priority, speed, (spare)
    cs = tv[0]
    cclr = tv[1]
    wts = tv[2]
    prio = tv[3]
    speed = tv[4]
    t2 = np.empty((3, n_tasks, 2))  # per task: point, normal, point velocity
    cpt = t2[0]
    cnorm = t2[1]
    pv = t2[2]
    pj = np.empty((n_tasks, 2, n))
    mn = np.empty((3, m, n))
    tj = mn[0]
    wj = mn[1]
    rhs = mn[2]
    wp = np.empty((n, m))
    mv = np.empty((2, m))
    target = mv[0]
    rw = mv[1]
    proj = np.empty((n, n))
    n2 = np.empty((3, 2, n))
    rmat = n2[0]
    w2 = n2[1]
    rp = np.empty((n, 2))
    nv = np.empty((2, n))
    av = nv[0]
    eev = nv[1]
    lu = np.empty((m, m))
    q2 = np.empty((2, 2))
    for i in range(start, stop):
        ex = pos[i, n, 0]
        ey = pos[i, n, 1]

        # End-effector Jacobian, straight-line step, its least-squares joint velocity.
        for j in range(n):
            je[0, j] = -(ey - pos[i, j, 1])
            je[1, j] = ex - pos[i, j, 0]
        ox = goal[i, 0] - ex
        oy = goal[i, 1] - ey
        distance = math.sqrt(ox * ox + oy * oy)
        scale = min(1.0, p[P_EE_SPEED] / max(distance, 1e-12))
        step0 = ox * scale
        step1 = oy * scale
        if damping != 0.0:
            # damped_pseudo_inverse's closed form for two rows, written out here: this one runs for every row.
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
        else:
            _pinv(je, je.shape[0], n, damping, jep, lu, rhs, w2, q2)
        for j in range(n):
            eev[j] = jep[j, 0] * step0 + jep[j, 1] * step1

        # Exact segment clearances (N, n, K) and the per-obstacle critical point.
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
                if active[i, k]:
                    lclr_out[i, link, k] = math.sqrt(gx * gx + gy * gy) - radii[i, k]
                else:
                    lclr_out[i, link, k] = np.inf
        # Critical points ("tasks"): one per obstacle (its closest link point, or the closest checked point), or one
        # per link and obstacle for "every_link", ordered t = link * K + k.
        mode = p[P_CHECKED]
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
                best_value = lclr_out[i, 0, k]
                for link in range(1, n):
                    if lclr_out[i, link, k] < best_value:
                        best_value = lclr_out[i, link, k]
                        best = link
                clink[t] = best
                cs[t] = s_all[best, k]
            else:
                # The report's points: base and joints (s = 0), the end-effector (s = 1), link midpoints (s = 0.5).
                k = t
                best_link = 0
                best_s = 0.0
                best_gap = np.inf
                first = True
                for pt in range(2 * n + 1):
                    if pt < n:
                        link = pt
                        s = 0.0
                    elif pt == n:
                        link = n - 1
                        s = 1.0
                    else:
                        link = pt - n - 1
                        s = 0.5
                    stx = pos[i, link, 0]
                    sty = pos[i, link, 1]
                    candx = stx + s * (pos[i, link + 1, 0] - stx)
                    candy = sty + s * (pos[i, link + 1, 1] - sty)
                    gx = candx - centers[i, k, 0]
                    gy = candy - centers[i, k, 1]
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
                fx = -dy
                fy = dx
                fnorm = math.sqrt(fx * fx + fy * fy)
                cnorm[t, 0] = fx / fnorm
                cnorm[t, 1] = fy / fnorm
            if every:
                cclr[t] = lclr_out[i, link, k]  # numpy takes the segment clearance itself here
            else:
                cclr[t] = gap - radii[i, k] if active[i, k] else np.inf

        # Row weights (fading) and priorities λ_k.
        dm = p[P_SAFETY]
        di = p[P_INFLUENCE]
        smooth = p[P_LAMBDA_MODE] == 0.0
        any_near = False
        most_critical = 0
        lam = 0.0
        for k in range(n_tasks):
            if smooth:
                x = (cclr[k] - dm) / (di - dm)
                if x < 0.0:
                    x = 0.0
                elif x > 1.0:
                    x = 1.0
                wk = 0.5 * (1.0 + math.cos(np.pi * x))
                wts[k] = wk
                prio[k] = wk
            else:
                wk = 1.0 if cclr[k] <= di else 0.0
                wts[k] = wk
                prio[k] = p[P_ALPHA] * wk
            if wk > 0.0:
                any_near = True
            if k == 0 or cclr[k] < cclr[most_critical]:
                most_critical = k
            if k == 0 or prio[k] > lam:
                lam = prio[k]

        if any_near:
            # Avoiding speeds (N, K).
            for k in range(n_tasks):
                if p[P_SPEED_MODE] != 0.0:
                    v = p[P_AVOID_SPEED]
                else:
                    v = min(p[P_AVOID_GAIN] * (dm - cclr[k]), p[P_MAX_AVOID])  # NaN only where cclr = inf: zeroed
                if p[P_FEEDFORWARD] != 0.0 and has_vel:
                    approach = vel[i, tk[k], 0] * cnorm[k, 0] + vel[i, tk[k], 1] * cnorm[k, 1]
                    v = v + wts[k] * max(approach, 0.0)
                speed[k] = v if math.isfinite(cclr[k]) else 0.0
            # Critical-point Jacobians (K, 2, n).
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
            full = p[P_AVOID_TASK] != 0.0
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
            unilateral = p[P_UNILATERAL] != 0.0
            ee_first = p[P_PRIORITY] != 0.0
            if unilateral:
                # t = u + λ (v − u)₊ with u the normal speed under the end-effector motion alone; eq. 6 (ee_first)
                # acts on top of that motion: only the shortfall λ (v − u)₊.
                for k in range(n_tasks):
                    for d in range(2):
                        acc = 0.0
                        for j in range(n):
                            acc += pj[k, d, j] * eev[j]
                        pv[k, d] = acc
                    normal_speed = pv[k, 0] * cnorm[k, 0] + pv[k, 1] * cnorm[k, 1]
                    boost = prio[k] * max(speed[k] - normal_speed, 0.0)
                    if ee_first:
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
            _pinv(wj, m, n, damping, wp, lu, rhs, w2, q2)
            for j in range(n):
                acc = 0.0
                for r in range(m):
                    acc += wp[j, r] * (rw[r] * target[r])
                av[j] = acc
            if ee_first:
                # ee_first (eq. 6): q̇ = J_e⁺ ẋ_e + (I − J_e⁺ J_e) q̇_A
                for ra in range(n):
                    acc = 0.0
                    for cb in range(n):
                        x = jep[ra, 0] * je[0, cb] + jep[ra, 1] * je[1, cb]
                        pab = (1.0 - x) if ra == cb else (0.0 - x)
                        acc += pab * av[cb]
                    jv_out[i, ra] = eev[ra] + acc
            else:
                for ra in range(n):
                    for cb in range(n):
                        x = 0.0
                        for r in range(m):
                            x += wp[ra, r] * wj[r, cb]
                        x = projector_weight * x
                        proj[ra, cb] = (1.0 - x) if ra == cb else (0.0 - x)
                if p[P_EE_NULL] == 0.0:
                    for ra in range(n):
                        acc = 0.0
                        for cb in range(n):
                            acc += proj[ra, cb] * eev[cb]
                        jv_out[i, ra] = av[ra] + acc
                else:
                    # Task priority proper: the best end-effector tracking the null space allows.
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
                    _pinv(rmat, rmat.shape[0], n, damping, rp, lu, rhs, w2, q2)
                    for j in range(n):
                        jv_out[i, j] = av[j] + (rp[j, 0] * res0 + rp[j, 1] * res1)
        else:
            for j in range(n):
                jv_out[i, j] = eev[j]

        mjs = p[P_MAX_JOINT_SPEED]
        if math.isfinite(mjs):
            peak = 0.0
            for j in range(n):
                mag = abs(jv_out[i, j])
                if j == 0 or mag > peak:
                    peak = mag
            factor = min(1.0, mjs / max(peak, 1e-300))
            for j in range(n):
                jv_out[i, j] = jv_out[i, j] * factor

        if any_near:
            cobs_out[i] = tk[most_critical]
            clink_out[i] = clink[most_critical]
            cpt_out[i, 0] = cpt[most_critical, 0]
            cpt_out[i, 1] = cpt[most_critical, 1]
            adir_out[i, 0] = cnorm[most_critical, 0]
            adir_out[i, 1] = cnorm[most_critical, 1]
            lam_out[i] = lam
        else:
            cobs_out[i] = -1
            clink_out[i] = -1
            cpt_out[i, 0] = ex
            cpt_out[i, 1] = ey
            adir_out[i, 0] = 0.0
            adir_out[i, 1] = 0.0
            lam_out[i] = 0.0


@njit(cache=True, error_model="numpy")
def controller_batch(pos, goal, centers, radii, vel, has_vel, active, p,
                     jv, lam, cobs, clink, cpt, adir, lclr):  # pragma: no cover - compiled
    """``from_positions`` for the whole batch into ``jv (N, n)``, ``lam (N,)``, ``critical_obstacle (N,)``,
    ``critical_link (N,)``, ``critical_point (N, 2)``, ``avoid_direction (N, 2)``, ``link_clearances (N, n, K)``."""
    _control_rows(0, pos.shape[0], pos, goal, centers, radii, vel, has_vel, active, p, jv, lam, cobs, clink, cpt,
                  adir, lclr)


@njit(cache=True, error_model="numpy", parallel=True)
def controller_batch_parallel(pos, goal, centers, radii, vel, has_vel, active, p, jv, lam, cobs, clink, cpt, adir,
                              lclr, chunk):  # pragma: no cover - compiled
    """:func:`controller_batch` on numba's thread pool (chunks of ``chunk`` rows)."""
    n_batch = pos.shape[0]
    n_chunks = (n_batch + chunk - 1) // chunk
    for c in prange(n_chunks):
        _control_rows(c * chunk, min((c + 1) * chunk, n_batch), pos, goal, centers, radii, vel, has_vel, active, p,
                      jv, lam, cobs, clink, cpt, adir, lclr)


# ----------------------------------------------------------------------------------------------------------
# The task: refresh, step, observation
# ----------------------------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def _refresh_rows(start, stop, q, goal, centers, radii, velocities, active, lengths, p,
                  pos, dist, jv, lam, cobs, clink, cpt, adir, lclr):  # pragma: no cover - compiled
    """``BatchedTask._refresh`` for rows ``start:stop`` (the controller sees ``where(active, radii, 0)``)."""
    n = q.shape[1]
    for i in range(start, stop):
        _joint_positions_row(q, lengths, pos, i)
        gx = pos[i, n, 0] - goal[i, 0]
        gy = pos[i, n, 1] - goal[i, 1]
        dist[i] = math.sqrt(gx * gx + gy * gy)
    # The controller reads a radius only where its obstacle is active: no need to mask them. (`has_vel` from a
    # run-time value, not the literal True: one compiled specialization of the controller for both callers.)
    has_vel = velocities.shape[0] >= 0
    _control_rows(start, stop, pos, goal, centers, radii, velocities, has_vel, active, p, jv, lam, cobs, clink, cpt,
                  adir, lclr)


@njit(cache=True, error_model="numpy")
def task_refresh(q, goal, centers, radii, velocities, active, lengths, p,
                 pos, jv, fctl, ictl, pctl, lclr):  # pragma: no cover - compiled
    """The present state's ``positions (N, n + 1, 2)``, controller ``jv (N, n)``, ``fctl = (goal_distance, lam)``,
    ``ictl = (critical_obstacle, critical_link)``, ``pctl = (critical_point, avoid_direction)``, ``lclr``."""
    _refresh_rows(0, q.shape[0], q, goal, centers, radii, velocities, active, lengths, p, pos, fctl[0], jv, fctl[1],
                  ictl[0], ictl[1], pctl[0], pctl[1], lclr)


@njit(cache=True, error_model="numpy")
def load_row(row, q0, goal0, centers0, velocities0, radii0, q, goal, centers, velocities, radii, active, keepout,
             base_keepout):  # pragma: no cover - compiled
    """``BatchedTask.load``'s writes for one row and instance (``k = len(radii0)`` obstacles, the rest cleared)."""
    n = q.shape[1]
    for j in range(n):
        q[row, j] = _wrap(q0[j])
    goal[row, 0] = goal0[0]
    goal[row, 1] = goal0[1]
    k_slots = centers.shape[1]
    k_obs = radii0.shape[0]
    for kk in range(k_slots):
        inside = kk < k_obs
        centers[row, kk, 0] = centers0[kk, 0] if inside else 0.0
        centers[row, kk, 1] = centers0[kk, 1] if inside else 0.0
        velocities[row, kk, 0] = velocities0[kk, 0] if inside else 0.0
        velocities[row, kk, 1] = velocities0[kk, 1] if inside else 0.0
        radii[row, kk] = radii0[kk] if inside else 0.0
        active[row, kk] = inside
    for kk in range(k_slots):
        # Never larger than the start distance, so that no obstacle jumps at its first step.
        cx = centers[row, kk, 0]
        cy = centers[row, kk, 1]
        limit = min(radii[row, kk] + base_keepout, math.sqrt(cx * cx + cy * cy))
        keepout[row, kk] = limit if (active[row, kk] and base_keepout > 0) else 0.0


@njit(cache=True, error_model="numpy")
def load_finish(index, elapsed, collided, n_collisions, path_length, previous_command, lclr,
                episode_min):  # pragma: no cover - compiled
    """``BatchedTask.load``'s episode counters for the new rows, after the refresh: zeroed, the start's clearance
    as the episode minimum, a start in collision counted."""
    n = lclr.shape[1]
    k_obs = lclr.shape[2]
    for e in range(index.shape[0]):
        i = index[e]
        low = np.inf
        for j in range(n):
            for k in range(k_obs):
                if lclr[i, j, k] < low:
                    low = lclr[i, j, k]
        elapsed[i] = 0
        path_length[i] = 0.0
        for j in range(previous_command.shape[1]):
            previous_command[i, j] = 0.0
        episode_min[i] = low
        collided[i] = low < 0
        n_collisions[i] = 1 if low < 0 else 0


# Task settings (float array): residual mode, max joint speed, residual scale, goal tolerance, terminate on
# collision, reward weights (progress, success, collision, action, smoothness), workspace half width.
T_RESIDUAL, T_MAX_JOINT_SPEED, T_RESIDUAL_SCALE, T_TOLERANCE, T_TERMINATE = 0, 1, 2, 3, 4
T_W_PROGRESS, T_W_SUCCESS, T_W_COLLISION, T_W_ACTION, T_W_SMOOTHNESS, T_HALF_WIDTH = 5, 6, 7, 8, 9, 10
N_TASK_PARAMS = 11

#: Rows of the step kernel's packed outputs (see :func:`task_step`).
STEP_FLOAT_ROWS = ("goal_distance", "lam", "goal_distance_info", "min_clearance", "episode_min_clearance",
                   "episode_min_clearance_info", "path_length_info", "cost", "reward_progress", "reward_success",
                   "reward_collision", "reward_action", "reward_smoothness", "reward")
STEP_JOINT_ROWS = ("q", "joint_velocity", "command", "controller_action")
STEP_INT_ROWS = ("critical_obstacle", "critical_link", "n_collisions_info")
STEP_BOOL_ROWS = ("is_collision", "goal_reached", "terminated", "is_success", "collided_info")


@njit(cache=True, error_model="numpy")
def _step_rows(start, stop, action, q, goal, centers, velocities, radii, active, keepout, jv_prev, pos_prev, d_prev,
               elapsed, n_collisions, collided, ep_min, path_length, prev_command, lengths, p, t,
               pos, nst, fst, ist, pst, lclr, cv, bst):  # pragma: no cover - compiled
    n = q.shape[1]
    k_obs = centers.shape[1]
    mjs = t[T_MAX_JOINT_SPEED]
    residual = t[T_RESIDUAL] != 0.0
    rs = t[T_RESIDUAL_SCALE]
    hw = t[T_HALF_WIDTH]
    new_q = nst[0]
    command = nst[2]
    cc = nst[3]
    new_c = cv[0]
    new_v = cv[1]
    r_act = fst[11]
    for i in range(start, stop):
        # Action and command; the joint update with wrap.
        act_sq = 0.0
        for j in range(n):
            a = min(max(action[i, j], -1.0), 1.0)
            c = min(max(jv_prev[i, j] / mjs, -1.0), 1.0)
            cc[i, j] = c
            cmd = min(max(c + rs * a, -1.0), 1.0) if residual else a
            command[i, j] = cmd
            new_q[i, j] = _wrap(q[i, j] + mjs * cmd)
            act_sq = a * a if j == 0 else act_sq + a * a
        r_act[i] = -t[T_W_ACTION] * (act_sq / n)
        # Obstacles: constant velocity, mirror bounce off the walls, then off the base keep-out disc.
        for k in range(k_obs):
            r = radii[i, k] if active[i, k] else 0.0
            limit = max(hw - r, 0.0)
            vx = velocities[i, k, 0]
            vy = velocities[i, k, 1]
            moving = vx != 0.0 or vy != 0.0
            mx = centers[i, k, 0] + vx
            my = centers[i, k, 1] + vy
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
            ko = keepout[i, k]
            if ko > 0.0 and moving:
                d = math.sqrt(mx * mx + my * my)
                if d < ko:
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
                    mx = rx * ko
                    my = ry * ko
            new_c[i, k, 0] = mx
            new_c[i, k, 1] = my
            new_v[i, k, 0] = nvx
            new_v[i, k, 1] = nvy
    dist = fst[0]
    _refresh_rows(start, stop, new_q, goal, new_c, radii, new_v, active, lengths, p, pos, dist, nst[1], fst[1],
                  ist[0], ist[1], pst[0], pst[1], lclr)
    for i in range(start, stop):
        low = np.inf
        for j in range(n):
            for k in range(k_obs):
                if lclr[i, j, k] < low:
                    low = lclr[i, j, k]
        hit = low < 0
        got = dist[i] < t[T_TOLERANCE]
        elapsed[i] += 1
        n_collisions[i] += 1 if hit else 0
        collided[i] = collided[i] or hit
        ddx = pos[i, n, 0] - pos_prev[i, n, 0]
        ddy = pos[i, n, 1] - pos_prev[i, n, 1]
        path_length[i] += math.sqrt(ddx * ddx + ddy * ddy)
        new_min = min(ep_min[i], low)
        fst[2, i] = dist[i]
        fst[3, i] = low
        fst[4, i] = new_min
        fst[5, i] = new_min
        fst[6, i] = path_length[i]
        fst[7, i] = 1.0 if hit else 0.0
        r_prog = t[T_W_PROGRESS] * (d_prev[i] - dist[i])
        r_succ = t[T_W_SUCCESS] * (1.0 if got else 0.0)
        r_coll = -t[T_W_COLLISION] * (1.0 if hit else 0.0)
        if elapsed[i] > 1:
            ch_sq = 0.0
            for j in range(n):
                ch = command[i, j] - prev_command[i, j]
                ch_sq = ch * ch if j == 0 else ch_sq + ch * ch
            r_smooth = -t[T_W_SMOOTHNESS] * (ch_sq / n)
        else:
            r_smooth = 0.0
        fst[8, i] = r_prog
        fst[9, i] = r_succ
        fst[10, i] = r_coll
        fst[12, i] = r_smooth
        fst[13, i] = r_prog + r_succ + r_coll + r_act[i] + r_smooth
        ist[2, i] = n_collisions[i]
        bst[0, i] = hit
        bst[1, i] = got
        bst[2, i] = got or (t[T_TERMINATE] != 0.0 and hit)
        bst[3, i] = got and not collided[i]
        bst[4, i] = collided[i]


@njit(cache=True, error_model="numpy")
def task_step(action, q, goal, centers, velocities, radii, active, keepout, jv_prev, pos_prev, d_prev, elapsed,
              n_collisions, collided, ep_min, path_length, prev_command, lengths, p, t,
              pos, nst, fst, ist, pst, lclr, cv, bst):  # pragma: no cover - compiled
    """One ``BatchedTask.step``. Updates ``elapsed``, ``n_collisions``, ``collided``, ``path_length`` in place (as the
    numpy code does) and writes the new state and the step's results into the packed outputs: ``pos (N, n + 1, 2)``,
    ``nst`` (:data:`STEP_JOINT_ROWS`, ``(4, N, n)``), ``fst`` (:data:`STEP_FLOAT_ROWS`), ``ist``
    (:data:`STEP_INT_ROWS`), ``pst = (critical_point, avoid_direction)``, ``lclr (N, n, K)``,
    ``cv = (centers, velocities)``, ``bst`` (:data:`STEP_BOOL_ROWS`)."""
    _step_rows(0, q.shape[0], action, q, goal, centers, velocities, radii, active, keepout, jv_prev, pos_prev, d_prev,
               elapsed, n_collisions, collided, ep_min, path_length, prev_command, lengths, p, t,
               pos, nst, fst, ist, pst, lclr, cv, bst)


@njit(cache=True, error_model="numpy", parallel=True)
def task_step_parallel(action, q, goal, centers, velocities, radii, active, keepout, jv_prev, pos_prev, d_prev,
                       elapsed, n_collisions, collided, ep_min, path_length, prev_command, lengths, p, t,
                       pos, nst, fst, ist, pst, lclr, cv, bst, chunk):  # pragma: no cover - compiled
    """:func:`task_step` on numba's thread pool."""
    n_batch = q.shape[0]
    n_chunks = (n_batch + chunk - 1) // chunk
    for c in prange(n_chunks):
        _step_rows(c * chunk, min((c + 1) * chunk, n_batch), action, q, goal, centers, velocities, radii, active,
                   keepout, jv_prev, pos_prev, d_prev, elapsed, n_collisions, collided, ep_min, path_length,
                   prev_command, lengths, p, t, pos, nst, fst, ist, pst, lclr, cv, bst)


@njit(cache=True, error_model="numpy")
def task_observe(q, pos, goal, centers, velocities, radii, active, lclr, jv, mjs, reach, residual, clip_value,
                 low, high, out):  # pragma: no cover - compiled
    """``BatchedTask.observe`` into ``out (N, D)`` float32: clipped into ``[low, high]`` in float64, then cast."""
    n_batch, n = q.shape
    k_obs = centers.shape[1]
    size = low.shape[0]
    row = np.empty(size)
    for i in range(n_batch):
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
                for e in range(6):
                    row[o + e] = 0.0
            o += 6
        for j in range(n):
            low_j = np.inf
            for k in range(k_obs):
                if lclr[i, j, k] < low_j:
                    low_j = lclr[i, j, k]
            row[o + j] = min(low_j, clip_value)
        o += n
        if residual:
            for j in range(n):
                row[o + j] = min(max(jv[i, j] / mjs, -1.0), 1.0)
        for e in range(size):
            out[i, e] = np.float32(min(max(row[e], low[e]), high[e]))
