"""Test oracle: the numpy twin of the route-choosing composition's decision path (``RouteChoicePolicy``), which the
package computes in numba (``redundant_avoid_env/route_geometry.py``).

This is the numpy implementation the policy had before its decision path was compiled (goal-frame features,
``argmax`` of the chooser's scores, every option's via-point, the target, the controller's call); the tests compare
the compiled path against it, choice for choice and action for action, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from redundant_avoid_env.arm import joint_positions_batch


def goal_frame_features(layout: Any, link_lengths: NDArray[np.float64],
                        observation: NDArray[np.floating]) -> NDArray[np.float32]:
    """``(N, F)`` the state in the goal's frame (the policy's ``goal_frame_features``, features only)."""
    obs = np.asarray(observation, dtype=np.float64)
    reach = float(layout.reach)
    goal = layout.goal(obs)
    angle = np.arctan2(goal[:, 1], goal[:, 0])
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]

    def turn(xy: NDArray[np.float64]) -> NDArray[np.float64]:  # rotate by -angle; xy (N, ..., 2)
        shape = (-1,) + (1,) * (xy.ndim - 2)
        c, s_ = cos.reshape(shape), sin.reshape(shape)
        return np.stack([c * xy[..., 0] + s_ * xy[..., 1], c * xy[..., 1] - s_ * xy[..., 0]], axis=-1)

    points = turn(joint_positions_batch(layout.joint_angles(obs), link_lengths)[:, 1:]) / reach
    links = np.diff(np.concatenate([np.zeros_like(points[:, :1]), points], axis=1), axis=1)
    directions = links / np.maximum(np.linalg.norm(links, axis=2, keepdims=True), 1e-9)
    slots = layout.obstacles(obs)
    present = slots.active[..., None].astype(np.float64)
    obstacles = np.concatenate([turn(slots.centers) / reach * present, turn(slots.velocities) * present,
                                slots.radii[..., None], present], axis=2)
    clearance = obs[:, layout.slices["link_clearance"]]
    n = points.shape[0]
    features = np.concatenate([np.linalg.norm(goal, axis=1, keepdims=True) / reach, points.reshape(n, -1),
                               directions.reshape(n, -1), obstacles.reshape(n, -1), clearance], axis=1)
    return features.astype(np.float32)


def blocking_obstacle(end_effector: NDArray[np.float64], goal: NDArray[np.float64], centers: NDArray[np.float64],
                      radii: NDArray[np.float64], active: NDArray[np.bool_]) -> tuple[NDArray[np.int64],
                                                                                       NDArray[np.bool_]]:
    """Per row, the active obstacle nearest the end-effector–goal segment net of its radius, and whether any is."""
    seg = goal - end_effector
    length_sq = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-12)
    t = np.clip(np.einsum("ikj,ij->ik", centers - end_effector[:, None, :], seg) / length_sq[:, None], 0.0, 1.0)
    nearest = end_effector[:, None, :] + t[:, :, None] * seg[:, None, :]
    gap = np.linalg.norm(nearest - centers, axis=2) - radii
    gap = np.where(active, gap, np.inf)
    return np.argmin(gap, axis=1), np.any(active, axis=1)


def vias(margins: tuple[float, ...], end_effector: NDArray[np.float64], goal: NDArray[np.float64],
         centers: NDArray[np.float64], radii: NDArray[np.float64], active: NDArray[np.bool_],
         angles: tuple[float, ...] = (90.0,)) -> NDArray[np.float64]:
    """``(N, K, 2)`` via-points of every option (``ViaPoints.vias``). ``angles`` other than the default: each
    side's via-points option by option, ``c + (r + m) (cos θ û ± sin θ p̂)`` (angles outer, margins inner)."""
    if tuple(angles) != (90.0,):
        return _angular_vias(margins, angles, end_effector, goal, centers, radii, active)
    out = np.repeat(goal[:, None, :], 1 + 2 * len(margins), axis=1)
    k, present = blocking_obstacle(end_effector, goal, centers, radii, active)
    rows = np.flatnonzero(present)
    if rows.size == 0:
        return out
    c = centers[rows, k[rows]]
    r = radii[rows, k[rows]]
    u = goal[rows] - c
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-9)
    normal = np.stack([-u[:, 1], u[:, 0]], axis=1)
    reach = r[:, None] + np.asarray(margins)[None, :]
    offsets = np.concatenate([reach, -reach], axis=1)[:, :, None]
    out[rows, 1:] = c[:, None, :] + offsets * normal[:, None, :]
    return out


def _angular_vias(margins: tuple[float, ...], angles: tuple[float, ...], end_effector: NDArray[np.float64],
                  goal: NDArray[np.float64], centers: NDArray[np.float64], radii: NDArray[np.float64],
                  active: NDArray[np.bool_]) -> NDArray[np.float64]:
    n = goal.shape[0]
    out = np.repeat(goal[:, None, :], 1 + 2 * len(angles) * len(margins), axis=1)
    k, present = blocking_obstacle(end_effector, goal, centers, radii, active)
    for i in np.flatnonzero(present):
        c, r = centers[i, k[i]], radii[i, k[i]]
        u = (goal[i] - c) / max(float(np.hypot(*(goal[i] - c))), 1e-9)
        p = np.array([-u[1], u[0]])
        option = 1
        for side in (1.0, -1.0):
            for angle in angles:
                theta = np.deg2rad(angle)
                for m in margins:
                    out[i, option] = c + (r + m) * (np.cos(theta) * u + side * np.sin(theta) * p)
                    option += 1
    assert out.shape[0] == n
    return out


def route_targets(all_vias: NDArray[np.float64], choice: NDArray[np.int64], end_effector: NDArray[np.float64],
                  goal: NDArray[np.float64], switch_radius: float) -> NDArray[np.float64]:
    """``(N, 2)``: the chosen option's via-point, or the goal once it is passed."""
    target = all_vias[np.arange(all_vias.shape[0]), choice]
    near = np.linalg.norm(end_effector - target, axis=1) < switch_radius
    past = np.linalg.norm(end_effector - goal, axis=1) <= np.linalg.norm(target - goal, axis=1)
    return np.where((near | past)[:, None], goal, target)


def decide(policy: Any, scores: Callable[[NDArray[np.float32]], NDArray[np.floating]],
           observation: NDArray[np.floating]) -> tuple[NDArray[np.int64], NDArray[np.float32]]:
    """``(choice (N,), action (N, n))`` of the numpy path, with ``policy``'s settings, layout and controller."""
    batch = np.asarray(observation, dtype=np.float32)
    layout, settings = policy.layout, policy.settings
    inputs = (batch if settings.inputs == "observation"
              else goal_frame_features(layout, policy.link_lengths, batch))
    choice = np.argmax(np.asarray(scores(inputs), dtype=np.float64), axis=1)
    obs = np.asarray(batch, dtype=np.float64)
    q, goal, ee = layout.joint_angles(obs), layout.goal(obs), layout.end_effector(obs)
    slots = layout.obstacles(obs)
    target = route_targets(vias(settings.margins, ee, goal, slots.centers, slots.radii, slots.active,
                                getattr(settings, "angles", (90.0,))), choice, ee, goal, settings.switch_radius)
    out = policy.controller(q, target, slots.centers, slots.radii, slots.velocities, slots.active)
    return choice, np.clip(out.joint_velocity / policy.max_joint_speed, -1.0, 1.0).astype(np.float32)
