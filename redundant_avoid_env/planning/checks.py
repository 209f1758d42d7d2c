"""Obstacle prediction and the exact check: :func:`predict_centers` (the env's own motion and bounces), the fine
clearance of a trajectory (:func:`trajectory_clearance`), and :func:`check_trajectory`, the exact certificate of any
joint trajectory at env steps (the closed-loop certificate's)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import validation
from ..arm import clearances_batch, joint_positions_batch
from ..obstacles import advance_obstacles, keepout_radii
from ..scenarios import Instance
from ..task import wrap_angle

__all__ = ["predict_centers", "trajectory_clearance", "TrajectoryCheck", "check_trajectory"]

FloatArray = NDArray[np.float64]


def predict_centers(centers: FloatArray, velocities: FloatArray, radii: FloatArray, n_steps: int,
                    workspace_half_width: float, keepout: FloatArray | float = 0.0) -> FloatArray:
    """Obstacle centres ``(n_steps + 1, K, 2)`` at env steps ``0 … n_steps``: the env's own motion rule
    (constant velocity, wall and base keep-out bounces)."""
    out = np.empty((n_steps + 1,) + centers.shape)
    c, v = centers[None].astype(np.float64), velocities[None].astype(np.float64)
    r = radii[None].astype(np.float64)
    kout = np.broadcast_to(np.asarray(keepout, np.float64), radii.shape)[None]
    out[0] = c[0]
    for t in range(n_steps):
        c, v = advance_obstacles(c, v, r, workspace_half_width, kout)
        out[t + 1] = c[0]
    return out


def _centers_at(track: FloatArray, times: FloatArray) -> FloatArray:
    """Centres at fractional env-step ``times`` (linear between the predicted steps; held after the last)."""
    times = np.clip(times, 0.0, track.shape[0] - 1)
    low = np.minimum(np.floor(times).astype(np.int64), track.shape[0] - 1)
    high = np.minimum(low + 1, track.shape[0] - 1)
    frac = (times - low)[:, None, None]
    return track[low] * (1 - frac) + track[high] * frac


def _interpolate(states: FloatArray, per_interval: int) -> FloatArray:
    """``states (T + 1, n)`` resampled at ``per_interval`` points per interval: ``(T · per_interval + 1, n)``."""
    w = (np.arange(per_interval) / per_interval)[None, :, None]
    inner = states[:-1, None, :] * (1 - w) + states[1:, None, :] * w
    return np.concatenate((inner.reshape(-1, states.shape[1]), states[-1:]), axis=0)


def trajectory_clearance(configs: FloatArray, link_lengths: FloatArray, centers: FloatArray, radii: FloatArray
                         ) -> FloatArray:
    """Smallest link clearance ``(M,)`` of each configuration ``(M, n)`` against its obstacles ``(M, K, 2)``."""
    if radii.size == 0:
        return np.full(configs.shape[0], np.inf)
    positions = joint_positions_batch(configs, link_lengths)
    clear = clearances_batch(positions, centers, np.broadcast_to(radii, centers.shape[:2]))
    return clear.min(axis=(1, 2))


def _check_inputs(q0: ArrayLike, goal: ArrayLike, centers: ArrayLike, velocities: ArrayLike | None, radii: ArrayLike,
                  n_joints: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    q = np.asarray(q0, dtype=np.float64)
    if q.shape != (n_joints,) or not np.all(np.isfinite(q)):
        raise ValueError(f"q0 must be {n_joints} finite numbers, got {q0!r}")
    g = np.asarray(goal, dtype=np.float64)
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise ValueError(f"goal must be 2 finite numbers, got {goal!r}")
    c = np.asarray(centers, dtype=np.float64)
    c = c.reshape(0, 2) if c.size == 0 else c
    if c.ndim != 2 or c.shape[1] != 2 or not np.all(np.isfinite(c)):
        raise ValueError(f"centers must be finite with shape (K, 2), got shape {c.shape}")
    v = np.zeros_like(c) if velocities is None else np.asarray(velocities, dtype=np.float64).reshape(c.shape)
    if not np.all(np.isfinite(v)):
        raise ValueError("velocities must be finite")
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if r.shape != (c.shape[0],) or not np.all(np.isfinite(r)) or np.any(r < 0):
        raise ValueError(f"radii must be {c.shape[0]} finite numbers >= 0, got {radii!r}")
    return q, g, c, v, r


@dataclass(frozen=True)
class TrajectoryCheck:
    """The exact check of a joint trajectory given at env steps (:func:`check_trajectory`).

    Attributes:
        steps: the checked trajectory ``(S + 1, n)`` (joint angles at env steps ``0 … S``, unwrapped).
        feasible: ``collision_free and goal_reached and speed_ok and starts_at_q0``.
        collision_free: no link touches an obstacle at ``check_resolution`` points per env step (joints linear
            between env steps, obstacles moved by the env's rule).
        goal_reached: the last state's end-effector is within ``goal_tolerance`` of the goal.
        speed_ok: no joint moves more than ``max_joint_speed`` in one env step.
        starts_at_q0: the first state is the instance's start.
        goal_error, min_clearance: end-effector distance to the goal at the end; smallest clearance checked.
    """

    steps: FloatArray = field(repr=False)
    feasible: bool
    collision_free: bool
    goal_reached: bool
    speed_ok: bool
    starts_at_q0: bool
    goal_error: float
    min_clearance: float

    @property
    def n_steps(self) -> int:
        return int(self.steps.shape[0] - 1)


def check_trajectory(
    steps: ArrayLike,
    instance: Instance,
    link_lengths: Sequence[float] | ArrayLike = (2.0,) * 6,
    max_joint_speed: float = 0.2,
    goal_tolerance: float = 0.05,
    check_resolution: int = 4,
    workspace_half_width: float = 15.0,
    base_keepout: float = 1.0,
) -> TrajectoryCheck:
    """Check a trajectory ``steps (S + 1, n)`` at env steps against an instance, with the planner's exact
    certificate: ``check_resolution`` points per env step (linear in joint space between steps, as the env moves
    the joints), every link against every obstacle moved by the env's own rule (:func:`predict_centers`: constant
    velocity, wall and base keep-out bounces, keep-out radii from ``base_keepout``), the joint-speed limit at every
    step, and the end within ``goal_tolerance`` of the goal. ``steps[0]`` must be ``instance.q0`` (mod 2π).

    A trajectory that passes is a certificate: it proves the instance solvable (whatever produced it). Angles may
    be wrapped: each step's change is taken mod 2π (``max_joint_speed < π``), so a wrapped trajectory is unwrapped
    before the check."""
    lengths = np.asarray(link_lengths, dtype=np.float64)
    q = np.asarray(steps, dtype=np.float64)
    n = lengths.shape[0]
    if q.ndim != 2 or q.shape[1] != n or q.shape[0] < 1 or not np.all(np.isfinite(q)):
        raise ValueError(f"steps must be a finite (S + 1, {n}) array, got shape {q.shape}")
    for name, value in (("max_joint_speed", max_joint_speed), ("goal_tolerance", goal_tolerance),
                        ("workspace_half_width", workspace_half_width)):
        validation.number_in_range(name, value, 0.0)
    if max_joint_speed >= math.pi:
        raise ValueError(f"max_joint_speed must be < pi (steps are unwrapped), got {max_joint_speed!r}")
    validation.integer_in_range("check_resolution", check_resolution, 1)
    q0, goal, centers, velocities, radii = _check_inputs(instance.q0, instance.goal, instance.centers,
                                                         instance.velocities, instance.radii, n)
    # Unwrap: the executed motion is the short way round (|Δq| <= max_joint_speed < π).
    q = q[0] + np.concatenate((np.zeros((1, n)), np.cumsum(wrap_angle(np.diff(q, axis=0)), axis=0)))
    starts = bool(np.max(np.abs(wrap_angle(q[0] - q0))) <= 1e-9)
    speed_ok = bool(np.all(np.abs(np.diff(q, axis=0)) <= max_joint_speed + 1e-9))
    res = int(check_resolution)
    if radii.size:
        keepout = keepout_radii(centers, radii, base_keepout)
        track = predict_centers(centers, velocities, radii, q.shape[0] - 1, workspace_half_width, keepout)
        fine = _interpolate(q, res)
        times = np.arange(fine.shape[0]) / res
        clearance = float(trajectory_clearance(fine, lengths, _centers_at(track, times), radii).min())
    else:
        clearance = math.inf
    end = joint_positions_batch(q[-1:], lengths)[0, -1]
    error = float(np.hypot(*(end - goal)))
    collision_free, reached = clearance > 0.0, error <= goal_tolerance
    return TrajectoryCheck(steps=q, feasible=bool(collision_free and reached and speed_ok and starts),
                           collision_free=bool(collision_free), goal_reached=bool(reached), speed_ok=speed_ok,
                           starts_at_q0=starts, goal_error=error, min_clearance=clearance)
