"""The ``end_effector`` action mode's kernel: a Cartesian end-effector velocity resolved into a normalized joint
command by the damped pseudo-inverse of the end-effector jacobian, scaled as a whole to the joint-speed limit
(:mod:`redundant_avoid_env.end_effector` documents the mode)."""

from __future__ import annotations

import numpy as np

from ._compile import _jit
from .geometry import damped_pseudo_inverse, joint_jacobian_column


@_jit
def end_effector_command_batch(pos, action, max_ee_speed, max_joint_speed, damping, out):  # pragma: no cover
    """Normalized joint commands ``out (N, n)`` for the end-effector actions ``action (N, 2)`` (clipped to
    ``[-1, 1]``) at the joint positions ``pos (N, n + 1, 2)`` (base first, end-effector last)."""
    n_rows = pos.shape[0]
    n = pos.shape[1] - 1
    jac = np.empty((2, n))
    jac_pinv = np.empty((n, 2))
    lu = np.empty((2, 2))
    rhs = np.empty((2, n))
    svd_w = np.empty((2, n + 1))
    svd_q = np.empty((2, 2))
    qdot = np.empty(n)
    for i in range(n_rows):
        ex = pos[i, n, 0]
        ey = pos[i, n, 1]
        for j in range(n):
            jac[0, j], jac[1, j] = joint_jacobian_column(ex, ey, pos[i, j, 0], pos[i, j, 1])
        damped_pseudo_inverse(jac, 2, n, damping, jac_pinv, lu, rhs, svd_w, svd_q)
        vx = max_ee_speed * min(max(action[i, 0], -1.0), 1.0)
        vy = max_ee_speed * min(max(action[i, 1], -1.0), 1.0)
        for j in range(n):
            qdot[j] = jac_pinv[j, 0] * vx + jac_pinv[j, 1] * vy
        largest = 0.0
        for j in range(n):
            largest = max(largest, abs(qdot[j]))
        # One factor for every joint: the end-effector keeps its direction when a joint hits its limit.
        scale = max_joint_speed / largest if largest > max_joint_speed else 1.0
        for j in range(n):
            out[i, j] = min(max(qdot[j] * scale / max_joint_speed, -1.0), 1.0)
