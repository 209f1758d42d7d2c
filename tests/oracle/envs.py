"""An env stepping the oracle's numpy task instead of the package's kernels."""

from __future__ import annotations

import gymnasium as gym

from . import controller as oracle_controller
from . import task as oracle_task


def with_oracle_task(env: gym.Env) -> gym.Env:
    """``env`` stepping the oracle's numpy task instead of the kernels (built from the same settings)."""
    base = env.unwrapped
    task = base.task
    base.task = oracle_task.BatchedTask(
        task.arm, oracle_controller.NullSpaceController(task.arm, task.controller.config), task.n_envs,
        task.n_obstacles, task.action_mode, task.max_joint_speed, task.residual_scale, task.goal_tolerance,
        task.terminate_on_collision, task.weights, task.workspace_half_width, task.base_keepout, task.max_radius,
        task.residual_gate, task.link_features)
    return env
