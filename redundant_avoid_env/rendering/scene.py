"""What one picture shows: :class:`SceneFrame`, built by the environment every frame, read by the renderer."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SceneFrame:
    """Everything one picture shows, in world units; built by the environment, read by :class:`ArmRenderer`."""

    joint_positions: np.ndarray  # (n+1, 2) base first, end-effector last, world units
    goal: np.ndarray  # (2,)
    goal_tolerance: float
    obstacle_centers: np.ndarray  # (K, 2)
    obstacle_radii: np.ndarray  # (K,)
    obstacle_velocities: np.ndarray  # (K, 2) world units per step
    obstacle_active: np.ndarray  # (K,) bool; inactive (padding) obstacles are not drawn
    influence_distance: float  # clearance at which avoidance starts: zone radius = radius + influence_distance
    critical_point: np.ndarray | None  # (2,) closest arm point to the most critical obstacle, None if no obstacle near
    avoid_direction: np.ndarray | None  # (2,) unit vector the controller pushes the critical point along
    trail: np.ndarray  # (T, 2) past end-effector positions (T may be 0)
    step: int
    goal_distance: float
    min_clearance: float  # may be +inf when there is no obstacle
    lam: float  # controller priority weight lambda in [0, 1] (may be >1 for report settings)
    collision: bool  # arm intersects an obstacle this step
    world_half_width: float  # the view shows [-w, w] x [-w, w]
