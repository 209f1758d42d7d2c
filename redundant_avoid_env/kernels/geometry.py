"""Geometry of the planar arm and its circular obstacles, compiled: forward kinematics, angle wrap, the damped
pseudo-inverse, link–obstacle clearances."""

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
