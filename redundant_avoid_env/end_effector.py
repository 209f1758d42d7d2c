"""The ``end_effector`` action mode: a Cartesian end-effector velocity resolved into joint velocities.

The agent's action ``a ∈ [-1, 1]²`` asks for the end-effector velocity ``v = max_ee_speed · a`` (world units per
step). The env resolves the arm's redundancy with the damped pseudo-inverse of the end-effector jacobian,
``q̇ = J⁺ v`` (:func:`~redundant_avoid_env.kernels.damped_pseudo_inverse`, the controller's ``damping``), and
scales ``q̇`` as a whole so that no joint exceeds ``max_joint_speed`` (the direction of the end-effector's motion is
kept). There is no obstacle avoidance in it: the agent must learn that.

With ``end_effector_null_space=True`` the action has ``2 + n`` entries: the last ``n``, times ``max_joint_speed``,
go through the null-space projector ``N = I − J⁺J``, so a learner can move the links (away from an obstacle)
without moving the end-effector (to first order), before the same joint-speed scaling.

One compiled function, :func:`end_effector_command_batch`, serves the single env (``N = 1``) and the vector env;
its output is the normalized joint command in ``[-1, 1]^n`` that the ``joint_velocity`` mode then applies.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ._jit import njit
from .kernels import damped_pseudo_inverse

__all__ = ["end_effector_command", "end_effector_command_batch", "end_effector_action_dim"]

_jit = njit(cache=True, error_model="numpy")


def end_effector_action_dim(n_joints: int, null_space: bool) -> int:
    """Length of the ``end_effector`` action: 2, or ``2 + n_joints`` with the null-space part."""
    return 2 + (n_joints if null_space else 0)


@_jit
def end_effector_command_batch(pos, action, max_ee_speed, max_joint_speed, damping, out):  # pragma: no cover
    """Normalized joint commands ``out (N, n)`` for the end-effector actions ``action (N, 2)`` or ``(N, 2 + n)``
    (clipped to ``[-1, 1]``) at the joint positions ``pos (N, n + 1, 2)`` (base first, end-effector last)."""
    n_rows = pos.shape[0]
    n = pos.shape[1] - 1
    null_space = action.shape[1] == 2 + n
    jac = np.empty((2, n))
    jac_pinv = np.empty((n, 2))
    lu = np.empty((2, 2))
    rhs = np.empty((2, n))
    svd_w = np.empty((2, n + 1))
    svd_q = np.empty((2, 2))
    qdot = np.empty(n)
    extra = np.empty(n)
    for i in range(n_rows):
        ex = pos[i, n, 0]
        ey = pos[i, n, 1]
        for j in range(n):  # revolute joint j at pos[i, j]: d(ee)/dq_j = ẑ × (ee − p_j)
            jac[0, j] = -(ey - pos[i, j, 1])
            jac[1, j] = ex - pos[i, j, 0]
        damped_pseudo_inverse(jac, 2, n, damping, jac_pinv, lu, rhs, svd_w, svd_q)
        vx = max_ee_speed * min(max(action[i, 0], -1.0), 1.0)
        vy = max_ee_speed * min(max(action[i, 1], -1.0), 1.0)
        for j in range(n):
            qdot[j] = jac_pinv[j, 0] * vx + jac_pinv[j, 1] * vy
        if null_space:
            for j in range(n):
                extra[j] = max_joint_speed * min(max(action[i, 2 + j], -1.0), 1.0)
            # N z = z − J⁺ (J z): two dot products instead of the n × n projector.
            jz0 = 0.0
            jz1 = 0.0
            for j in range(n):
                jz0 += jac[0, j] * extra[j]
                jz1 += jac[1, j] * extra[j]
            for j in range(n):
                qdot[j] += extra[j] - (jac_pinv[j, 0] * jz0 + jac_pinv[j, 1] * jz1)
        largest = 0.0
        for j in range(n):
            largest = max(largest, abs(qdot[j]))
        # One factor for every joint: the end-effector keeps its direction when a joint hits its limit.
        scale = max_joint_speed / largest if largest > max_joint_speed else 1.0
        for j in range(n):
            out[i, j] = min(max(qdot[j] * scale / max_joint_speed, -1.0), 1.0)


def end_effector_command(pos: NDArray[np.float64], action: NDArray[np.float64], max_ee_speed: float,
                         max_joint_speed: float, damping: float) -> NDArray[np.float64]:
    """:func:`end_effector_command_batch` into a new ``(N, n)`` array (``pos`` and ``action`` batched)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    action = np.ascontiguousarray(action, dtype=np.float64)
    out = np.empty((pos.shape[0], pos.shape[1] - 1))
    end_effector_command_batch(pos, action, float(max_ee_speed), float(max_joint_speed), float(damping), out)
    return out
