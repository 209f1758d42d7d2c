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

One compiled function, :func:`~redundant_avoid_env.kernels.end_effector_command_batch`, serves the single env (``N = 1``) and the vector env;
its output is the normalized joint command in ``[-1, 1]^n`` that the ``joint_velocity`` mode then applies.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .kernels import end_effector_command_batch

__all__ = ["END_EFFECTOR_ACTION_DIM", "end_effector_command", "end_effector_command_batch"]

#: Length of the ``end_effector`` action: a planar velocity.
END_EFFECTOR_ACTION_DIM = 2


def end_effector_command(pos: NDArray[np.float64], action: NDArray[np.float64], max_ee_speed: float,
                         max_joint_speed: float, damping: float) -> NDArray[np.float64]:
    """:func:`end_effector_command_batch` into a new ``(N, n)`` array (``pos`` and ``action`` batched)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    action = np.ascontiguousarray(action, dtype=np.float64)
    out = np.empty((pos.shape[0], pos.shape[1] - 1))
    end_effector_command_batch(pos, action, float(max_ee_speed), float(max_joint_speed), float(damping), out)
    return out
