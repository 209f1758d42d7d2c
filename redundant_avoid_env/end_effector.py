"""The ``end_effector`` action mode: a Cartesian end-effector velocity resolved into joint velocities.

The agent's action ``a ∈ [-1, 1]²`` asks for the end-effector velocity ``v = max_ee_speed · a`` (world units per
step). The env resolves the arm's redundancy with the damped pseudo-inverse of the end-effector jacobian,
``q̇ = J⁺ v`` (:func:`~redundant_avoid_env.kernels.damped_pseudo_inverse`, the controller's ``damping``), and
scales ``q̇`` as a whole so that no joint exceeds ``max_joint_speed`` (the direction of the end-effector's motion is
kept). There is no obstacle avoidance in it: the agent must learn that.

No null-space part: an extra ``n`` action entries through ``I − J⁺J`` (moving the links, not the end-effector)
was tried and dropped. A scripted straight-line reach on level 0 with a hand-written null-space push away from the
nearest obstacle collided in 3.5 % of 1000 validation episodes against 4.7 % without it (intervals overlap): most
collisions of a straight line are with the last two links (73 of 110 in 2000 episodes), which only a detour of the
end-effector avoids.

One compiled function, :func:`end_effector_command_batch`, serves the single env (``N = 1``) and the vector env;
its output is the normalized joint command in ``[-1, 1]^n`` that the ``joint_velocity`` mode then applies.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ._jit import njit
from .kernels import damped_pseudo_inverse

__all__ = ["END_EFFECTOR_ACTION_DIM", "end_effector_command", "end_effector_command_batch"]

_jit = njit(cache=True, error_model="numpy")


#: Length of the ``end_effector`` action: a planar velocity.
END_EFFECTOR_ACTION_DIM = 2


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
        for j in range(n):  # revolute joint j at pos[i, j]: d(ee)/dq_j = ẑ × (ee − p_j)
            jac[0, j] = -(ey - pos[i, j, 1])
            jac[1, j] = ex - pos[i, j, 0]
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


def end_effector_command(pos: NDArray[np.float64], action: NDArray[np.float64], max_ee_speed: float,
                         max_joint_speed: float, damping: float) -> NDArray[np.float64]:
    """:func:`end_effector_command_batch` into a new ``(N, n)`` array (``pos`` and ``action`` batched)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    action = np.ascontiguousarray(action, dtype=np.float64)
    out = np.empty((pos.shape[0], pos.shape[1] - 1))
    end_effector_command_batch(pos, action, float(max_ee_speed), float(max_joint_speed), float(damping), out)
    return out
