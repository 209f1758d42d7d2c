"""The null-space controller, one batch row at a time: end-effector motion, critical points, priorities, avoiding
speed, the eq. 6 / eq. 8 combination and the joint-speed limit; :func:`controller_rows` runs them over rows."""

from __future__ import annotations

import math

import numpy as np

from ._compile import _jit, _row, borrowed, keep_alive
from .geometry import (
    _pinv_svd,
    damped_pseudo_inverse,
    damped_two_rows,
    joint_jacobian_column,
    link_point_gap,
    segment_clearances_at,
)
from .settings import (
    C_ALPHA,
    C_AVOID_GAIN,
    C_AVOID_SPEED,
    C_AVOID_TASK,
    C_CHECKED,
    C_DAMPING,
    C_EE_NULL,
    C_EE_SPEED,
    C_EE_WAYPOINTS,
    C_FEEDFORWARD,
    C_INFLUENCE,
    C_LAMBDA_MODE,
    C_MAX_AVOID,
    C_MAX_JOINT_SPEED,
    C_PRIORITY,
    C_SAFETY,
    C_SPEED_MODE,
    C_UNILATERAL,
)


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
        je[0, j], je[1, j] = joint_jacobian_column(ex, ey, pos[i, j, 0], pos[i, j, 1])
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
        # damped_pseudo_inverse's two-row closed form, inlined: this runs for every row, and a call with array
        # arguments costs more than the formula.
        damped_two_rows(je, n, damping, jep)
    else:  # damped_pseudo_inverse's μ = 0 path, inlined (a call keeps numba from pruning reference counts)
        _pinv_svd(je, 2, n, jep, svd_w, svd_q)
    for j in range(n):
        eev[j] = jep[j, 0] * step0 + jep[j, 1] * step1
    return step0, step1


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
                # radius 0: the checked point nearest the centre
                gap, _, _, _, _ = link_point_gap(pos[i, link, 0], pos[i, link, 1], pos[i, link + 1, 0],
                                                 pos[i, link + 1, 1], s, centers[i, k, 0], centers[i, k, 1], 0.0)
                if first or gap < best_gap:
                    best_gap = gap
                    best_link = link
                    best_s = s
                    first = False
            clink[t] = best_link
            cs[t] = best_s
        tk[t] = k
        link = clink[t]
        gap, px, py, nx, ny = link_point_gap(pos[i, link, 0], pos[i, link, 1], pos[i, link + 1, 0],
                                             pos[i, link + 1, 1], cs[t], centers[i, k, 0], centers[i, k, 1],
                                             radii[i, k])
        cpt[t, 0] = px
        cpt[t, 1] = py
        cnorm[t, 0] = nx
        cnorm[t, 1] = ny
        if every:
            cclr[t] = lclr[i, link, k]
        else:
            cclr[t] = gap if active[i, k] else np.inf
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
                pj[k, 0, j], pj[k, 1, j] = joint_jacobian_column(px, py, pos[i, j, 0], pos[i, j, 1])
            else:
                pj[k, 0, j] = 0.0
                pj[k, 1, j] = 0.0


# Over the ~100-line target (106 lines), kept whole for now: one equation (eq. 6 or 8) whose branches (priority,
# avoid task, unilateral targets, end-effector null space) share the same work buffers; a split into the
# avoiding task's rows and targets and the prioritized combination is the natural cut, to be done with a
# bit-identity fingerprint of every controller mode and an interleaved bench.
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
    (λ = 0, -1, -1 and the end-effector when nothing is near): :func:`controller_rows_in` with its work buffers
    allocated for this call."""
    work = controller_workspace(pos.shape[1] - 1, centers.shape[1], p[C_CHECKED] == 2.0)
    controller_rows_in(work, rows, pos, goal, centers, radii, vel, has_vel, active, p, jv, lam, cobs, clink_out,
                       crit_pt, crit_dir, lclr)
    keep_alive(work)  # the buffers' owners, until the borrowed views are done with


@_row
def controller_rows_in(work, rows, pos, goal, centers, radii, vel, has_vel, active, p,
                       jv, lam, cobs, clink_out, crit_pt, crit_dir, lclr):  # pragma: no cover - compiled
    """:func:`controller_rows` in the work buffers ``work`` (:func:`controller_workspace` of the same ``n``,
    ``K`` and checked points; the caller keeps them alive), so that a caller that runs the controller at every
    step of a loop allocates them once.

    The row loop lives here, the buffers bound once before it: every array a row function receives costs an
    atomic reference-count increment and decrement per call, so per row only the row's own views are taken."""
    n = pos.shape[1] - 1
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


@_jit
def controller_batch(pos, goal, centers, radii, vel, has_vel, active, p,
                     jv, lam, cobs, clink, cpt, adir, lclr):  # pragma: no cover - compiled
    """:func:`controller_rows` over a batch: ``pos (N, n + 1, 2)``, ``goal (N, 2)``, ``centers/vel (N, K, 2)``,
    ``radii/active (N, K)`` into the ``ControllerOutput`` fields (:func:`controller_batch_in`, its buffers
    allocated for this call)."""
    work = controller_workspace(pos.shape[1] - 1, centers.shape[1], p[C_CHECKED] == 2.0)
    controller_batch_in(work, np.arange(pos.shape[0]), pos, goal, centers, radii, vel, has_vel, active, p, jv, lam,
                        cobs, clink, cpt, adir, lclr)


@_jit
def controller_batch_in(work, rows, pos, goal, centers, radii, vel, has_vel, active, p,
                        jv, lam, cobs, clink, cpt, adir, lclr):  # pragma: no cover - compiled
    """:func:`controller_rows_in` for the batch rows ``rows``, in the caller's work buffers
    (:func:`controller_workspace`): the compiled entry point of a loop that runs the controller at every step.
    (:func:`controller_batch` calls it, so the controller's row loop is compiled once for both.)"""
    controller_rows_in(work, rows, pos, goal, centers, radii, vel, has_vel, active, p, jv, lam, cobs, clink, cpt,
                       adir, lclr)


@_jit
def critical_points_batch(pos, centers, radii, active, mode, link, s, point, clearance,  # pragma: no cover
                          normal, lclr):
    """:func:`critical_points` over a batch (``(N, tasks)`` outputs) and the ``(N, n, K)`` link clearances."""
    n = pos.shape[1] - 1
    k_obs = centers.shape[1]
    s_all = np.empty((n, k_obs))
    obstacle = np.empty(link.shape[1], dtype=np.int64)
    for i in range(pos.shape[0]):
        segment_clearances_at(pos, centers, radii, active, i, s_all, lclr)
        critical_points(pos, centers, radii, active, i, mode, s_all, lclr, link[i], obstacle, s[i], clearance[i],
                        point[i], normal[i])
