"""The end-effector action modes' kernel: a Cartesian end-effector velocity resolved into a normalized joint
command by the damped pseudo-inverse of the end-effector jacobian, scaled as a whole to the joint-speed limit, plus
(``end_effector_null_space`` mode) a joint velocity through the null-space projector ``I − J⁺J`` with lower
priority (:mod:`redundant_avoid_env.end_effector` documents the modes)."""

from __future__ import annotations

import numpy as np

from ._compile import _jit
from .geometry import damped_pseudo_inverse, joint_jacobian_column


@_jit
def end_effector_command_batch(pos, action, max_ee_speed, max_joint_speed, damping, out):  # pragma: no cover
    """Normalized joint commands ``out (N, n)`` for the end-effector actions ``action (N, 2)`` or ``(N, 2 + n)``
    (clipped to ``[-1, 1]``) at the joint positions ``pos (N, n + 1, 2)`` (base first, end-effector last).

    ``action[:, :2]`` is the end-effector velocity ``v / max_ee_speed``; ``action[:, 2:]`` (if present) a joint
    velocity ``z / max_joint_speed`` projected into the null space, ``q̇ = J⁺ v + α (I − J⁺J) z``, where ``α ∈
    [0, 1]`` is the largest factor that keeps every joint within ``max_joint_speed``: the end-effector motion has
    priority, as in the report's eq. 8."""
    n_rows = pos.shape[0]
    n = pos.shape[1] - 1
    null_space = action.shape[1] > 2
    jac = np.empty((2, n))
    jac_pinv = np.empty((n, 2))
    lu = np.empty((2, 2))
    rhs = np.empty((2, n))
    svd_w = np.empty((2, n + 1))
    svd_q = np.empty((2, 2))
    qdot = np.empty(n)
    z = np.empty(n)
    secondary = np.empty(n)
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
            qdot[j] *= scale
        if null_space:
            for j in range(n):
                z[j] = max_joint_speed * min(max(action[i, 2 + j], -1.0), 1.0)
            # (I − J⁺J) z = z − J⁺ (J z): two rows, no n × n matrix.
            jz0 = 0.0
            jz1 = 0.0
            for j in range(n):
                jz0 += jac[0, j] * z[j]
                jz1 += jac[1, j] * z[j]
            for j in range(n):
                secondary[j] = z[j] - (jac_pinv[j, 0] * jz0 + jac_pinv[j, 1] * jz1)
            # The largest α ≤ 1 with |q̇_j + α s_j| ≤ max_joint_speed for every j (|q̇_j| ≤ max_joint_speed holds).
            alpha = 1.0
            for j in range(n):
                s = secondary[j]
                if s > 0.0:
                    alpha = min(alpha, max(max_joint_speed - qdot[j], 0.0) / s)
                elif s < 0.0:
                    alpha = min(alpha, max(max_joint_speed + qdot[j], 0.0) / -s)
            for j in range(n):
                qdot[j] += alpha * secondary[j]
        for j in range(n):
            out[i, j] = min(max(qdot[j] / max_joint_speed, -1.0), 1.0)
