"""The kernels' settings and outputs as numbers: the ``C_*`` (controller) and ``T_*`` (task) indices of their float
settings arrays, the option codes, the reward terms' order and the rows of the step's packed outputs."""

from __future__ import annotations

import numpy as np

C_PRIORITY, C_AVOID_TASK, C_LAMBDA_MODE, C_ALPHA, C_SPEED_MODE, C_AVOID_SPEED, C_AVOID_GAIN = 0, 1, 2, 3, 4, 5, 6
C_MAX_AVOID, C_FEEDFORWARD, C_UNILATERAL, C_SAFETY, C_INFLUENCE, C_EE_SPEED, C_DAMPING = 7, 8, 9, 10, 11, 12, 13
C_MAX_JOINT_SPEED, C_CHECKED, C_EE_NULL, C_EE_WAYPOINTS = 14, 15, 16, 17
N_CONTROLLER_PARAMS = 18

#: ``ControllerConfig`` option values as the codes the kernels branch on.
CODES = {
    "priority": {"avoid_first": 0.0, "ee_first": 1.0},
    "avoid_task": {"normal": 0.0, "full": 1.0},
    "lambda_mode": {"smooth": 0.0, "constant": 1.0},
    "avoid_speed_mode": {"proximity": 0.0, "constant": 1.0},
    "checked_points": {"segments": 0.0, "joints_and_midpoints": 1.0, "every_link": 2.0},
    "ee_in_null_space": {"projected": 0.0, "optimal": 1.0},
    "ee_waypoints": {"exact": 0.0, "intermediate": 1.0, "intermediate_unrounded": 2.0},
}
_CONTROLLER_FIELDS = (
    (C_PRIORITY, "priority"), (C_AVOID_TASK, "avoid_task"), (C_LAMBDA_MODE, "lambda_mode"), (C_ALPHA, "alpha"),
    (C_SPEED_MODE, "avoid_speed_mode"), (C_AVOID_SPEED, "avoid_speed"), (C_AVOID_GAIN, "avoid_gain"),
    (C_MAX_AVOID, "max_avoid_speed"), (C_FEEDFORWARD, "obstacle_feedforward"), (C_UNILATERAL, "unilateral"),
    (C_SAFETY, "safety_distance"), (C_INFLUENCE, "influence_distance"), (C_EE_SPEED, "ee_speed"),
    (C_DAMPING, "damping"), (C_MAX_JOINT_SPEED, "max_joint_speed"), (C_CHECKED, "checked_points"),
    (C_EE_NULL, "ee_in_null_space"), (C_EE_WAYPOINTS, "ee_waypoints"),
)


def controller_params(config: object) -> np.ndarray:
    """A ``ControllerConfig`` as the kernels' ``(N_CONTROLLER_PARAMS,)`` read-only float array."""
    p = np.zeros(N_CONTROLLER_PARAMS)
    for index, name in _CONTROLLER_FIELDS:
        value = getattr(config, name)
        p[index] = CODES[name][value] if name in CODES else float(value)
    p.setflags(write=False)
    return p


# Task settings. Action modes: 0 joint velocity, 1 residual, 2 the controller's raw command (the evaluation
# protocols: no normalization, no speed clip). Collision rules: 0 exact segment clearance, 1 the report's
# joints and link midpoints within T_REPORT_DISTANCE of an obstacle centre. Gates: 0 none, 1 λ, 2 look-ahead.
# T_LOOK_AHEAD_APPLIED: the link features' look-ahead under 0 the controller's next command, 1 the command applied
# on the last step (end_effector mode, so that no controller output enters its observation).
(T_ACTION_MODE, T_MAX_JOINT_SPEED, T_RESIDUAL_SCALE, T_TOLERANCE, T_TERMINATE, T_HALF_WIDTH, T_WRAP, T_GATE,
 T_GATE_LOW, T_GATE_HIGH, T_COLLISION_RULE, T_REPORT_DISTANCE, T_LINK_FEATURES, T_CLEARANCE_CLIP, T_REACH,
 T_PROXIMITY_MARGIN, T_BASE_KEEPOUT, T_SIDE_FEATURES, T_LOOK_AHEAD_APPLIED) = range(19)
N_TASK_PARAMS = 19
ACTION_JOINT_VELOCITY, ACTION_RESIDUAL, ACTION_CONTROLLER = 0.0, 1.0, 2.0

#: The reward terms, in the order of the kernels' weight array and output rows (``info["reward_<term>"]``);
#: each has one formula in :func:`reward_terms` and a weight field of ``task.RewardWeights``.
REWARD_TERMS = ("progress", "success", "collision", "action", "smoothness", "proximity")
R_PROGRESS, R_SUCCESS, R_COLLISION, R_ACTION, R_SMOOTHNESS, R_PROXIMITY = range(len(REWARD_TERMS))

# Rows of the step's packed outputs (one allocation per kind instead of one per array).
F_GOAL_DISTANCE, F_LAMBDA, F_MIN_CLEARANCE, F_EPISODE_MIN, F_PATH_LENGTH, F_REWARD, F_COST = range(7)
F_TERMS = 7  # then one row per reward term
N_FLOAT_ROWS = F_TERMS + len(REWARD_TERMS)
I_CRITICAL_OBSTACLE, I_CRITICAL_LINK, I_N_COLLISIONS, I_ELAPSED = range(4)
B_COLLISION, B_REACHED, B_TERMINATED, B_SUCCESS, B_COLLIDED = range(5)
J_Q, J_JOINT_VELOCITY, J_COMMAND, J_CONTROLLER_ACTION = range(4)

__all__ = sorted([name for name in globals() if name.isupper() and not name.startswith("_")] + ["controller_params"])
