"""The end-effector action modes: a Cartesian end-effector velocity resolved into joint velocities.

The agent's action ``a ∈ [-1, 1]²`` asks for the end-effector velocity ``v = max_ee_speed · a`` (world units per
step). The env resolves the arm's redundancy with the damped pseudo-inverse of the end-effector jacobian,
``q̇ = J⁺ v`` (:func:`~redundant_avoid_env.kernels.damped_pseudo_inverse`, the controller's ``damping``), and
scales ``q̇`` as a whole so that no joint exceeds ``max_joint_speed`` (the direction of the end-effector's motion is
kept). There is no obstacle avoidance in it: the agent must learn that.

``end_effector_null_space`` mode adds ``n`` action entries ``a[2:]``: a joint velocity
``z = max_joint_speed · a[2:]`` through the null-space projector, ``q̇ = J⁺ v + α (I − J⁺J) z``. It moves the
links without moving the end-effector (to first order), so the agent can steer the arm's posture around an
obstacle while it reaches. The end-effector part has priority, as in the report's eq. 8: ``α ∈ [0, 1]`` is the
largest factor that keeps every joint within ``max_joint_speed`` after the end-effector part has been scaled.
Neither mode avoids obstacles.

Why it exists: a scripted straight-line reach with a hand-written null-space push away from the nearest obstacle
collided in 3.5 % of 1000 level-0 validation episodes against 4.7 % without it (intervals overlap), so the plain
``end_effector`` mode has none; but the learned ``end_effector`` SAC policy (``models/level0_ee_sac``) still
collides in 3.85 % of held-out episodes, two thirds of them with the inner links early in the episode, which only
posture control (not an end-effector detour) avoids.

One compiled function, :func:`~redundant_avoid_env.kernels.end_effector_command_batch`, serves the single env
(``N = 1``) and the vector env; its output is the normalized joint command in ``[-1, 1]^n`` that the
``joint_velocity`` mode then applies.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .kernels import end_effector_command_batch

__all__ = ["END_EFFECTOR_ACTION_DIM", "end_effector_action_dim", "end_effector_command", "end_effector_command_batch"]

#: Length of the ``end_effector`` action: a planar velocity.
END_EFFECTOR_ACTION_DIM = 2


def end_effector_action_dim(action_mode: str, n_joints: int) -> int:
    """Length of an action in ``action_mode``: 2 (``end_effector``), ``2 + n`` (``end_effector_null_space``),
    else ``n`` (a joint command)."""
    if action_mode == "end_effector":
        return END_EFFECTOR_ACTION_DIM
    if action_mode == "end_effector_null_space":
        return END_EFFECTOR_ACTION_DIM + n_joints
    return n_joints


def end_effector_command(pos: NDArray[np.float64], action: NDArray[np.float64], max_ee_speed: float,
                         max_joint_speed: float, damping: float) -> NDArray[np.float64]:
    """:func:`end_effector_command_batch` into a new ``(N, n)`` array (``pos`` and ``action`` batched; ``action``
    ``(N, 2)`` or, with a null-space part, ``(N, 2 + n)``)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    action = np.ascontiguousarray(action, dtype=np.float64)
    out = np.empty((pos.shape[0], pos.shape[1] - 1))
    end_effector_command_batch(pos, action, float(max_ee_speed), float(max_joint_speed), float(damping), out)
    return out
