"""Test oracle: the two evaluation protocols' own numpy episode loops, as the package had them before they
became runs of the task core (``redundant_avoid_env.evaluation``). Pass them an oracle controller."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from redundant_avoid_env.arm import FloatArray, PlanarArm, joint_positions_batch
from redundant_avoid_env.evaluation import EpisodeResults
from redundant_avoid_env.scenarios import REPORT_COLLISION_DISTANCE, Instance

from .controller import NullSpaceController, _checked_points_table
from .geometry import clearances_batch
from .obstacles import advance_obstacles

WORKSPACE_HALF_WIDTH = 15.0


def _report_collision(positions: FloatArray, centers: FloatArray) -> NDArray[np.bool_]:
    """Any joint or link midpoint within the report's collision distance of any centre, ``(E,)``."""
    midpoints = 0.5 * (positions[:, 1:] + positions[:, :-1])
    points = np.concatenate((positions, midpoints), axis=1)
    gaps = np.linalg.norm(points[:, :, None, :] - centers[:, None, :, :], axis=-1)
    return np.any(gaps < REPORT_COLLISION_DISTANCE, axis=(1, 2))


def _report_min_gap(positions: FloatArray, centers: FloatArray, radii: FloatArray) -> FloatArray:
    n_links = positions.shape[1] - 1
    links, s = _checked_points_table(n_links)
    points = positions[:, links] + s[None, :, None] * (positions[:, links + 1] - positions[:, links])
    gaps = np.linalg.norm(points[:, :, None, :] - centers[:, None, :, :], axis=-1) - radii[:, None, :]
    return np.min(gaps, axis=(1, 2))


def rollout_report(
    arm: PlanarArm, controller: NullSpaceController, instances: Instance, frames: int = 200, tolerance: float = 0.1
) -> EpisodeResults:
    """Run a batch of instances (``q0 (E, n)`` …) under the report's Table-1 protocol."""
    q = instances.q0.copy()
    centers = instances.centers.copy()
    velocities = instances.velocities.copy()
    n_episodes = q.shape[0]
    active = np.ones(instances.radii.shape, dtype=bool)
    collided = np.zeros(n_episodes, dtype=bool)
    min_clearance = np.full(n_episodes, np.inf)
    steps_to_goal = np.full(n_episodes, -1, dtype=np.int64)
    path_length = np.zeros(n_episodes)
    change_sq = np.zeros(n_episodes)
    previous = np.zeros_like(q)
    positions = joint_positions_batch(q, arm.link_lengths)
    for frame in range(frames):
        collided |= _report_collision(positions, centers)
        min_clearance = np.minimum(min_clearance, _report_min_gap(positions, centers, instances.radii))
        distance = np.linalg.norm(positions[:, -1] - instances.goal, axis=-1)
        steps_to_goal = np.where((steps_to_goal < 0) & (distance < tolerance), frame, steps_to_goal)
        out = controller.from_positions(positions, instances.goal, centers, instances.radii, velocities, active)
        qdot = out.joint_velocity
        change_sq += np.sum((qdot - previous) ** 2, axis=-1) if frame else 0.0
        previous = qdot
        q = q + qdot
        centers, velocities = advance_obstacles(centers, velocities, instances.radii, WORKSPACE_HALF_WIDTH)
        new_positions = joint_positions_batch(q, arm.link_lengths)
        path_length += np.linalg.norm(new_positions[:, -1] - positions[:, -1], axis=-1)
        positions = new_positions
    final_distance = np.linalg.norm(positions[:, -1] - instances.goal, axis=-1)
    reached = final_distance < tolerance
    steps_to_goal = np.where((steps_to_goal < 0) & reached, frames, steps_to_goal)
    return EpisodeResults(
        success=reached & ~collided,
        collided=collided,
        reached=reached,
        min_clearance=min_clearance,
        steps_to_goal=steps_to_goal,
        path_length=path_length,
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
) -> EpisodeResults:
    """Run a batch of instances under the strict protocol: exact clearance, success on first arrival."""
    q = instances.q0.copy()
    centers = instances.centers.copy()
    velocities = instances.velocities.copy()
    radii = instances.radii
    n_episodes = q.shape[0]
    active = np.ones(radii.shape, dtype=bool)
    done = np.zeros(n_episodes, dtype=bool)
    collided = np.zeros(n_episodes, dtype=bool)
    reached = np.zeros(n_episodes, dtype=bool)
    min_clearance = np.full(n_episodes, np.inf)
    steps_to_goal = np.full(n_episodes, -1, dtype=np.int64)
    path_length = np.zeros(n_episodes)
    change_sq = np.zeros(n_episodes)
    n_changes = np.zeros(n_episodes)
    previous = np.zeros_like(q)
    positions = joint_positions_batch(q, arm.link_lengths)
    if radii.shape[1]:
        # The start counts: a pinned instance may begin in collision (the strict sampler never draws one).
        min_clearance = np.min(clearances_batch(positions, centers, radii), axis=(1, 2))
        collided = min_clearance < 0
    for frame in range(1, frames + 1):
        out = controller.from_positions(positions, instances.goal, centers, radii, velocities, active)
        qdot = np.where(done[:, None], 0.0, out.joint_velocity)
        if frame > 1:
            change_sq += np.where(done, 0.0, np.sum((qdot - previous) ** 2, axis=-1))
            n_changes += ~done
        previous = qdot
        q = q + qdot
        moved, moved_velocities = advance_obstacles(centers, velocities, radii, WORKSPACE_HALF_WIDTH, base_keepout)
        centers = np.where(done[:, None, None], centers, moved)
        velocities = np.where(done[:, None, None], velocities, moved_velocities)
        new_positions = joint_positions_batch(q, arm.link_lengths)
        path_length += np.where(done, 0.0, np.linalg.norm(new_positions[:, -1] - positions[:, -1], axis=-1))
        positions = new_positions
        clearance = np.min(clearances_batch(positions, centers, radii), axis=(1, 2)) if radii.shape[1] else np.inf
        min_clearance = np.where(done, min_clearance, np.minimum(min_clearance, clearance))
        collided |= ~done & (clearance < 0)
        distance = np.linalg.norm(positions[:, -1] - instances.goal, axis=-1)
        arrived = ~done & (distance < tolerance)
        steps_to_goal = np.where(arrived, frame, steps_to_goal)
        reached |= arrived
        done |= arrived
    final_distance = np.linalg.norm(positions[:, -1] - instances.goal, axis=-1)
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
