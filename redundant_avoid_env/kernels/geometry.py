"""Geometry of the planar arm and its obstacles, written once and compiled: forward kinematics, the Jacobian's
columns, the damped pseudo-inverse, angle wrap, and where a link meets an obstacle.

:func:`link_obstacle_gap` (gap, closest point, normal), :func:`closest_fraction` and :func:`link_point_gap` are
the only functions that know the obstacle's shape (a circle: centre and radius). The controller, the task, the
observation, the look-ahead gate, the safety shield, the planner's factors and ``arm.clearances_batch`` all go
through them, so another shape is a change of this module. (Not the strict protocol's sampler: it mirrors
``scenarios``' numpy test of sampled circles number for number, ``math.hypot`` included.)"""

from __future__ import annotations

import math

import numpy as np

from ._compile import _EPS, _jit, _row


@_row
def wrap_angle(x):  # pragma: no cover - compiled
    """``np.mod(x + π, 2π) - π``: numba's float ``%`` is Python's floor modulo, as numpy's. Inside ``[0, 2π)`` the
    modulo is the number itself (exactly), which spares the call for nearly every angle."""
    shifted = x + np.pi
    if not 0.0 <= shifted < 2 * np.pi:
        shifted = shifted % (2 * np.pi)
    return shifted - np.pi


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
def joint_jacobian_column(px, py, jx, jy):  # pragma: no cover - compiled
    """Column ``j`` of the position Jacobian of a point ``p`` of the arm for the revolute joint at ``(jx, jy)``:
    ``∂p/∂q_j = perp(p − p_j) = (−(p_y − j_y), p_x − j_x)`` (for the joints up to the point's link; zero beyond)."""
    return -(py - jy), px - jx


@_row
def damped_two_rows(jac, n, damping, out):  # pragma: no cover - compiled
    """``J⁺ = Jᵀ (J Jᵀ + μ² I)⁻¹`` of a two-row ``jac[:2, :n]`` into ``out[:n, :2]`` in closed form (``μ > 0``):
    :func:`damped_pseudo_inverse`'s two-row case, inlined where a call with array arguments costs more than it."""
    mu2 = damping * damping
    g00 = 0.0
    g01 = 0.0
    g11 = 0.0
    for j in range(n):
        g00 += jac[0, j] * jac[0, j]
        g01 += jac[0, j] * jac[1, j]
        g11 += jac[1, j] * jac[1, j]
    a = g00 + mu2
    d = g11 + mu2
    det = a * d - g01 * g01
    i00 = d / det
    i01 = -g01 / det
    i11 = a / det
    for j in range(n):
        out[j, 0] = jac[0, j] * i00 + jac[1, j] * i01
        out[j, 1] = jac[0, j] * i01 + jac[1, j] * i11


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
        damped_two_rows(jac, n, damping, out)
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
# A link and an obstacle: the one place that knows the obstacle's shape (a circle: centre and radius)
# ----------------------------------------------------------------------------------------------------------


@_row
def closest_fraction(ax, ay, bx, by, cx, cy):  # pragma: no cover - compiled
    """Fraction ``s ∈ [0, 1]`` along the link ``a → b`` of its point nearest the obstacle centred at ``c`` (the
    centre's projection onto the segment, clamped)."""
    dx = bx - ax
    dy = by - ay
    s = ((cx - ax) * dx + (cy - ay) * dy) / (dx * dx + dy * dy)
    if s < 0.0:
        s = 0.0
    elif s > 1.0:
        s = 1.0
    return s


@_row
def link_point_gap(ax, ay, bx, by, s, cx, cy, radius):  # pragma: no cover - compiled
    """The point ``p = a + s (b − a)`` of the link ``a → b``, its gap to the circle ``(c, radius)``, ``|p − c| −
    radius`` (radius 0: the distance to the centre), and the unit normal from the obstacle to ``p`` (the link's left
    normal where ``p`` sits on the centre). Returns ``(gap, px, py, nx, ny)``."""
    dx = bx - ax
    dy = by - ay
    px = ax + s * dx
    py = ay + s * dy
    awx = px - cx
    awy = py - cy
    distance = math.sqrt(awx * awx + awy * awy)
    if distance > 1e-9:
        den = max(distance, 1e-9)
        nx = awx / den
        ny = awy / den
    else:
        fnorm = math.sqrt(dy * dy + dx * dx)
        nx = -dy / fnorm
        ny = dx / fnorm
    return distance - radius, px, py, nx, ny


@_row
def link_obstacle_gap(ax, ay, bx, by, cx, cy, radius):  # pragma: no cover - compiled
    """Gap between the link segment ``a → b`` and the circle ``(c, radius)`` (negative: they overlap), with the
    link's closest point ``p`` (at fraction ``s``) and the unit normal from the obstacle to ``p``. Returns ``(gap, s,
    px, py, nx, ny)``.

    The gap is ``|(c − a) − s (b − a)| − radius``: the clearance the env, the shield and the planner's check report
    (:func:`link_point_gap` at the same ``s`` measures ``|p − c|``, which may differ in the last bit)."""
    s = closest_fraction(ax, ay, bx, by, cx, cy)
    dx = bx - ax
    dy = by - ay
    gx = (cx - ax) - s * dx
    gy = (cy - ay) - s * dy
    gap = math.sqrt(gx * gx + gy * gy) - radius
    _, px, py, nx, ny = link_point_gap(ax, ay, bx, by, s, cx, cy, radius)
    return gap, s, px, py, nx, ny


@_row
def segment_clearances_at(pos, centers, radii, active, i, s_all, lclr):  # pragma: no cover - compiled
    """Exact clearance ``lclr[i] (n, K)`` of every link segment of row ``i`` to every circle (``+inf`` for inactive
    ones) and the fraction ``s_all (n, K)`` along the link of its closest point (``pos (N, n + 1, 2)``, ``centers
    (N, K, 2)``, ``radii/active (N, K)``, ``lclr (N, n, K)``): :func:`link_obstacle_gap` of each pair."""
    n = pos.shape[1] - 1
    k_obs = centers.shape[1]
    for link in range(n):
        for k in range(k_obs):
            gap, s, _, _, _, _ = link_obstacle_gap(pos[i, link, 0], pos[i, link, 1], pos[i, link + 1, 0],
                                                   pos[i, link + 1, 1], centers[i, k, 0], centers[i, k, 1],
                                                   radii[i, k])
            s_all[link, k] = s
            lclr[i, link, k] = gap if active[i, k] else np.inf


@_row
def segment_clearances(pos, centers, radii, active, s_all, lclr):  # pragma: no cover - compiled
    """:func:`segment_clearances_at` of one row: ``pos (n + 1, 2)``, ``centers (K, 2)``, ``radii/active (K,)`` into
    ``lclr (n, K)``."""
    segment_clearances_at(pos[np.newaxis], centers[np.newaxis], radii[np.newaxis], active[np.newaxis], 0, s_all,
                          lclr[np.newaxis])


@_row
def link_gap(pos, link, cx, cy, radius):  # pragma: no cover - compiled
    """:func:`link_obstacle_gap`'s gap of link ``link`` of one arm pose ``pos (n + 1, 2)``."""
    gap, _, _, _, _, _ = link_obstacle_gap(pos[link, 0], pos[link, 1], pos[link + 1, 0], pos[link + 1, 1], cx, cy,
                                           radius)
    return gap


@_jit
def link_gaps_batch(pos, centers, radii, s, gaps):  # pragma: no cover - compiled
    """:func:`link_obstacle_gap` of every link of ``pos (N, n + 1, 2)`` and every circle ``centers (N, K, 2)``,
    ``radii (N, K)``: the fractions ``s (N, n, K)`` and gaps ``gaps (N, n, K)`` (every circle counts)."""
    for i in range(pos.shape[0]):
        for link in range(pos.shape[1] - 1):
            for k in range(centers.shape[1]):
                gap, frac, _, _, _, _ = link_obstacle_gap(pos[i, link, 0], pos[i, link, 1], pos[i, link + 1, 0],
                                                          pos[i, link + 1, 1], centers[i, k, 0], centers[i, k, 1],
                                                          radii[i, k])
                s[i, link, k] = frac
                gaps[i, link, k] = gap
