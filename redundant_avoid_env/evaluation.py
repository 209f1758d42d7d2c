"""Batched rollouts of the analytic controller and the metrics of the two evaluation protocols.

* :func:`rollout_report` — Table 1 exactly as the report counted it: a collision is any joint (base included) or
  link midpoint within :data:`~redundant_avoid_env.scenarios.REPORT_COLLISION_DISTANCE` of the obstacle centre,
  checked before each update (frame 0 included); success is the end-effector within 0.1 of the goal at the
  last frame. Episodes never stop early.
* :func:`rollout_strict` — our metric: exact segment clearance; success is the end-effector first coming within
  ``goal_tolerance`` of the goal with no collision before; obstacles move (and bounce) as in the env.

Both are runs of the env's task core (:class:`~redundant_avoid_env.task.BatchedTask` in ``"controller"`` action
mode: the controller's raw command, angles not wrapped), every episode of the batch at once; they differ only in
the task's collision rule (``"report_points"`` / ``"segments"``) and in what is scored when.
:func:`episode_quota` splits a number of episodes over sub-envs (the vector-env runs of :mod:`agents.evaluation.harness`
and :mod:`agents.policies.planner`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .arm import FloatArray, PlanarArm
from .controller import NullSpaceController
from .scenarios import Instance
from .task import BatchedTask, RewardWeights

WORKSPACE_HALF_WIDTH = 15.0


@dataclass
class EpisodeResults:
    """Per-episode outcomes of a batch ``(E,)``; ``steps_to_goal`` is -1 where the goal was never reached."""

    success: NDArray[np.bool_]
    collided: NDArray[np.bool_]
    reached: NDArray[np.bool_]
    min_clearance: FloatArray
    steps_to_goal: NDArray[np.int64]
    path_length: FloatArray
    smoothness: FloatArray  # RMS change of the joint velocity between steps
    final_distance: FloatArray

    @property
    def episodes(self) -> int:
        return int(self.success.shape[0])

    def summary(self) -> dict[str, object]:
        """The report's 2x2 table and our aggregate figures, JSON-ready."""
        n = self.episodes
        table = {
            "collision_and_not_reached": int(np.sum(self.collided & ~self.reached)),
            "collision_and_reached": int(np.sum(self.collided & self.reached)),
            "no_collision_and_not_reached": int(np.sum(~self.collided & ~self.reached)),
            "success": int(np.sum(self.success)),
        }
        finite = np.isfinite(self.min_clearance)
        reached = self.steps_to_goal >= 0
        return {
            "episodes": n,
            "success_rate": float(np.mean(self.success)) if n else 0.0,
            "collision_rate": float(np.mean(self.collided)) if n else 0.0,
            "not_reached_rate": float(np.mean(~self.reached)) if n else 0.0,
            "table": table,
            "mean_min_clearance": float(np.mean(self.min_clearance[finite])) if np.any(finite) else float("inf"),
            "mean_steps_to_goal": float(np.mean(self.steps_to_goal[reached])) if np.any(reached) else float("nan"),
            "mean_path_length": float(np.mean(self.path_length)) if n else 0.0,
            "mean_smoothness": float(np.mean(self.smoothness)) if n else 0.0,
        }


def episode_quota(n_episodes: int, n_envs: int) -> NDArray[np.int64]:
    """How many episodes each sub-env runs: as even as possible, the first ones taking the remainder."""
    quota = np.full(n_envs, n_episodes // n_envs, dtype=np.int64)
    quota[: n_episodes % n_envs] += 1
    return quota


def protocol_task(arm: PlanarArm, controller: NullSpaceController, instances: Instance, tolerance: float,
                  collision_rule: str, keepout: FloatArray | float = 0.0) -> BatchedTask:
    """A :class:`BatchedTask` loaded with the batched ``instances`` (``q0 (E, n)`` …), stepping the controller's
    raw command under ``collision_rule``; ``keepout`` is each obstacle's base keep-out radius (``(E, K)`` or a
    scalar; 0: none)."""
    n_episodes, n_obstacles = instances.radii.shape
    task = BatchedTask(
        arm, controller, n_episodes, n_obstacles, "controller", max_joint_speed=1.0, residual_scale=0.0,
        goal_tolerance=tolerance, terminate_on_collision=False, reward_weights=RewardWeights(),
        workspace_half_width=WORKSPACE_HALF_WIDTH, base_keepout=0.0,
        max_radius=float(np.max(instances.radii, initial=1.0)), collision_rule=collision_rule, wrap_angles=False,
    )
    task.load_arrays(np.arange(n_episodes), instances.q0, instances.goal, instances.centers, instances.velocities,
                     instances.radii, np.full(n_episodes, n_obstacles))
    task.keepout = np.array(np.broadcast_to(keepout, (n_episodes, n_obstacles)), dtype=np.float64)
    return task


def rollout_report(
    arm: PlanarArm, controller: NullSpaceController, instances: Instance, frames: int = 200, tolerance: float = 0.1
) -> EpisodeResults:
    """Run a batch of instances (``q0 (E, n)`` …) under the report's Table-1 protocol."""
    task = protocol_task(arm, controller, instances, tolerance, "report_points")
    n_episodes, n = instances.q0.shape
    no_action = np.zeros((n_episodes, n))
    collided = task.collided.copy()  # frame 0 (the start) is checked too
    min_clearance = task.min_clearance.copy()
    steps_to_goal = np.where(task.goal_distance < tolerance, 0, -1)
    change_sq = np.zeros(n_episodes)
    previous = task.control.joint_velocity
    for frame in range(frames):
        qdot = task.control.joint_velocity
        if frame:
            change_sq += np.sum((qdot - previous) ** 2, axis=-1)
        previous = qdot
        _, _, info = task.step(no_action)
        if frame + 1 < frames:  # frames 1 … frames-1 are checked before their update; the last state is not
            collided |= info["is_collision"]
            min_clearance = np.minimum(min_clearance, task.min_clearance)
            steps_to_goal = np.where((steps_to_goal < 0) & (task.goal_distance < tolerance), frame + 1, steps_to_goal)
    final_distance = task.goal_distance.copy()
    reached = final_distance < tolerance
    steps_to_goal = np.where((steps_to_goal < 0) & reached, frames, steps_to_goal)
    return EpisodeResults(
        success=reached & ~collided,
        collided=collided,
        reached=reached,
        min_clearance=min_clearance,
        steps_to_goal=steps_to_goal,
        path_length=task.path_length.copy(),
        smoothness=np.sqrt(change_sq / max(frames - 1, 1) / arm.n_joints),
        final_distance=final_distance,
    )


def rollout_strict(
    arm: PlanarArm,
    controller: NullSpaceController,
    instances: Instance,
    frames: int = 200,
    tolerance: float = 0.1,
    base_keepout: FloatArray | float = 0.0,
    on_frame: Callable[[BatchedTask], None] | None = None,
) -> EpisodeResults:
    """Run a batch of instances under the strict protocol: exact clearance, success on first arrival (after
    which the episode's figures are frozen). ``base_keepout``: each obstacle's keep-out radius; ``on_frame``:
    called with the task at every frame, before its update (e.g. to record the states)."""
    task = protocol_task(arm, controller, instances, tolerance, "segments", base_keepout)
    n_episodes, n = instances.q0.shape
    no_action = np.zeros((n_episodes, n))
    done = np.zeros(n_episodes, dtype=bool)
    # The start counts: a pinned instance may begin in collision (the strict sampler never draws one).
    collided = task.collided.copy()
    reached = np.zeros(n_episodes, dtype=bool)
    min_clearance = task.min_clearance.copy()
    steps_to_goal = np.full(n_episodes, -1, dtype=np.int64)
    path_length = np.zeros(n_episodes)
    final_distance = task.goal_distance.copy()
    change_sq = np.zeros(n_episodes)
    n_changes = np.zeros(n_episodes)
    previous = np.zeros((n_episodes, n))
    for frame in range(1, frames + 1):
        if on_frame is not None:
            on_frame(task)
        qdot = np.where(done[:, None], 0.0, task.control.joint_velocity)
        if frame > 1:
            change_sq += np.where(done, 0.0, np.sum((qdot - previous) ** 2, axis=-1))
            n_changes += ~done
        previous = qdot
        task.step(no_action)
        live = ~done
        path_length = np.where(live, task.path_length, path_length)
        final_distance = np.where(live, task.goal_distance, final_distance)
        clearance = task.min_clearance
        min_clearance = np.where(live, np.minimum(min_clearance, clearance), min_clearance)
        collided |= live & (clearance < 0)
        arrived = live & (task.goal_distance < tolerance)
        steps_to_goal = np.where(arrived, frame, steps_to_goal)
        reached |= arrived
        done |= arrived
    return EpisodeResults(
        success=reached & ~collided,
        collided=collided,
        reached=reached,
        min_clearance=min_clearance,
        steps_to_goal=steps_to_goal,
        path_length=path_length,
        smoothness=np.sqrt(change_sq / np.maximum(n_changes, 1) / arm.n_joints),
        final_distance=final_distance,
    )
