"""The factor graph's compiled pieces: the interval factor (joint-speed and obstacle hinges) and the goal factor,
their errors and Jacobians, the GTSAM callbacks around them, and the obstacle-aware damped-least-squares IK of the
initialisations.

The compiled functions call each other through this module's globals, so swapping them for their ``py_func``
here (the planner benchmark's plain-Python reference) swaps the whole chain.
"""

from __future__ import annotations

from typing import Any

import gtsam
import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..kernels import closest_fraction, damped_two_rows, joint_jacobian_column, joint_positions, link_point_gap

__all__ = ["interval_error", "goal_error"]

FloatArray = NDArray[np.float64]


# Kinematics, the jacobian, the pseudo-inverse and the link–obstacle gap are the kernels' (kernels.geometry).
@numba.njit(cache=True)
def _positions(q: FloatArray, lengths: FloatArray) -> FloatArray:
    out = np.empty((q.shape[0] + 1, 2))
    joint_positions(q, lengths, out)
    return out


@numba.njit(cache=True)
def _interval_error(qa: FloatArray, qb: FloatArray, lengths: FloatArray, centers: FloatArray, radii: FloatArray,
                    eps: float, vmax: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Error and Jacobians of the interval factor; ``centers (S, K, 2)`` at the ``S`` checked sub-steps
    ``w = (s + 1) / S`` of the interval."""
    n = qa.shape[0]
    n_sub, k_obs = centers.shape[0], centers.shape[1]
    m = n + n_sub * n * k_obs
    err = np.zeros(m)
    ha = np.zeros((m, n))
    hb = np.zeros((m, n))
    for j in range(n):
        d = qb[j] - qa[j]
        if d > vmax:
            err[j] = d - vmax
            hb[j, j] = 1.0
            ha[j, j] = -1.0
        elif d < -vmax:
            err[j] = -d - vmax
            hb[j, j] = -1.0
            ha[j, j] = 1.0
    q = np.empty(n)
    row = n
    for s in range(n_sub):
        w = (s + 1.0) / n_sub
        for j in range(n):
            q[j] = qa[j] + w * (qb[j] - qa[j])
        pos = _positions(q, lengths)
        for i in range(n):
            ax, ay, bx, by = pos[i, 0], pos[i, 1], pos[i + 1, 0], pos[i + 1, 1]
            for k in range(k_obs):
                cx, cy = centers[s, k, 0], centers[s, k, 1]
                t = closest_fraction(ax, ay, bx, by, cx, cy)
                clearance, px, py, nx, ny = link_point_gap(ax, ay, bx, by, t, cx, cy, radii[k])
                if clearance < eps:
                    err[row] = eps - clearance
                    # d(error)/dq_j = −n · ∂p/∂q_j (n from the obstacle to the closest point p) for the joints
                    # j <= i that move the point.
                    for j in range(i + 1):
                        jx, jy = joint_jacobian_column(px, py, pos[j, 0], pos[j, 1])
                        g = -(nx * jx + ny * jy)
                        ha[row, j] = (1.0 - w) * g
                        hb[row, j] = w * g
                row += 1
    return err, ha, hb


@numba.njit(cache=True)
def _goal_error(q: FloatArray, lengths: FloatArray, goal: FloatArray) -> tuple[FloatArray, FloatArray]:
    n = q.shape[0]
    pos = _positions(q, lengths)
    err = np.empty(2)
    err[0] = pos[n, 0] - goal[0]
    err[1] = pos[n, 1] - goal[1]
    jac = np.empty((2, n))
    for j in range(n):
        jac[0, j], jac[1, j] = joint_jacobian_column(pos[n, 0], pos[n, 1], pos[j, 0], pos[j, 1])
    return err, jac


@numba.njit(cache=True)
def _ik(seed: FloatArray, goal: FloatArray, lengths: FloatArray, centers: FloatArray, radii: FloatArray,
        eps: float, iterations: int, damping: float) -> FloatArray:
    """Damped-least-squares IK of the end-effector position from ``seed``, with a null-space term pushing links
    out of the obstacles' ``eps`` band (``centers (K, 2)`` static)."""
    n = seed.shape[0]
    q = seed.copy()
    for _ in range(iterations):
        err, jac = _goal_error(q, lengths, goal)
        pinv = np.empty((n, 2))
        damped_two_rows(jac, n, damping, pinv)  # J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹
        dq = np.empty(n)
        for j in range(n):
            dq[j] = -(pinv[j, 0] * err[0] + pinv[j, 1] * err[1])
        # Null-space clearance ascent.
        pos = _positions(q, lengths)
        grad = np.zeros(n)
        for i in range(n):
            ax, ay, bx, by = pos[i, 0], pos[i, 1], pos[i + 1, 0], pos[i + 1, 1]
            for k in range(centers.shape[0]):
                cx, cy = centers[k, 0], centers[k, 1]
                t = closest_fraction(ax, ay, bx, by, cx, cy)
                dist, px, py, nx, ny = link_point_gap(ax, ay, bx, by, t, cx, cy, 0.0)  # radius 0: to the centre
                if dist - radii[k] < eps and dist > 1e-12:
                    for j in range(i + 1):
                        jx, jy = joint_jacobian_column(px, py, pos[j, 0], pos[j, 1])
                        grad[j] -= -(nx * jx + ny * jy) * (eps - dist + radii[k])
        jg0, jg1 = 0.0, 0.0
        for j in range(n):
            jg0 += jac[0, j] * grad[j]
            jg1 += jac[1, j] * grad[j]
        for j in range(n):  # null-space projection (I − J⁺J) of the clearance gradient
            dq[j] += 0.5 * (grad[j] - pinv[j, 0] * jg0 - pinv[j, 1] * jg1)
        step = np.max(np.abs(dq))
        if step > 0.3:
            dq *= 0.3 / step
        q += dq
        if step < 1e-9:
            break
    return q


def interval_error(qa: ArrayLike, qb: ArrayLike, link_lengths: ArrayLike, centers: ArrayLike, radii: ArrayLike,
                   safety_margin: float, max_step: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The interval factor's error ``(n + S n K,)`` and Jacobians with respect to ``qa`` and ``qb``."""
    return _interval_error(np.asarray(qa, np.float64), np.asarray(qb, np.float64),
                           np.asarray(link_lengths, np.float64), np.asarray(centers, np.float64).reshape(
                               np.shape(centers)[0], -1, 2), np.asarray(radii, np.float64).ravel(),
                           float(safety_margin), float(max_step))


def goal_error(q: ArrayLike, link_lengths: ArrayLike, goal: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """End-effector position minus ``goal`` ``(2,)`` and its Jacobian ``(2, n)``."""
    return _goal_error(np.asarray(q, np.float64), np.asarray(link_lengths, np.float64), np.asarray(goal, np.float64))


def _interval_callback(centers: FloatArray, radii: FloatArray, lengths: FloatArray, eps: float, vmax: float) -> Any:
    def error(this: gtsam.CustomFactor, values: gtsam.Values, jacobians: Any) -> FloatArray:
        keys = this.keys()
        err, ha, hb = _interval_error(values.atVector(keys[0]), values.atVector(keys[1]), lengths, centers, radii,
                                      eps, vmax)
        if jacobians is not None:
            jacobians[0] = ha
            jacobians[1] = hb
        return err

    return error


def _goal_callback(goal: FloatArray, lengths: FloatArray) -> Any:
    def error(this: gtsam.CustomFactor, values: gtsam.Values, jacobians: Any) -> FloatArray:
        err, jac = _goal_error(values.atVector(this.keys()[0]), lengths, goal)
        if jacobians is not None:
            jacobians[0] = jac
        return err

    return error

