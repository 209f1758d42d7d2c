"""Test oracle: the numpy twin of the analytic controller, which the package computes in numba (kernels.py).

This is the numpy implementation the package had before the compiled row functions became its only one; the
tests compare the kernels against it. Every function works on a batch (leading dimension ``N``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from redundant_avoid_env.arm import (
    FloatArray,
    PlanarArm,
    end_effector_jacobian_from_positions,
    joint_positions_batch,
    point_jacobian_from_positions,
)
from redundant_avoid_env.controller import ControllerConfig

from .geometry import segment_closest_points


class CriticalPoints(NamedTuple):
    """Per obstacle, the closest point of the arm (batch ``N``, obstacles ``K``)."""

    link: NDArray[np.int64]  # (N, K)
    s: FloatArray  # (N, K) fraction along the link
    point: FloatArray  # (N, K, 2)
    clearance: FloatArray  # (N, K) signed, +inf for inactive obstacles
    normal: FloatArray  # (N, K, 2) unit vector from the obstacle to the point


class ControllerOutput(NamedTuple):
    joint_velocity: FloatArray  # (N, n), per step, after the joint-speed limit
    lam: FloatArray  # (N,) priority weight of the avoiding task (max over obstacles)
    critical_obstacle: NDArray[np.int64]  # (N,) most critical obstacle, -1 if none is active
    critical_link: NDArray[np.int64]  # (N,) link holding the critical point, -1 if none
    critical_point: FloatArray  # (N, 2), NaN-free: the end-effector position if none
    avoid_direction: FloatArray  # (N, 2), unit normal pushed along, zeros if none
    link_clearances: FloatArray  # (N, n, K) exact segment clearances (+inf for inactive obstacles)


# ----------------------------------------------------------------------------------------------------------
# Small pure functions of the hot path
# ----------------------------------------------------------------------------------------------------------


def damped_pseudo_inverse(jacobian: FloatArray, damping: float) -> FloatArray:
    """``J⁺ = Jᵀ (J Jᵀ + μ² I)⁻¹`` for a batch ``(N, m, n)``; ``μ = 0`` gives the Moore–Penrose inverse (SVD)."""
    if damping == 0.0:
        return np.linalg.pinv(jacobian)
    m = jacobian.shape[-2]
    gram = jacobian @ np.swapaxes(jacobian, -1, -2)
    mu2 = damping * damping
    if m == 1:
        return np.swapaxes(jacobian, -1, -2) / (gram + mu2)
    if m == 2:
        # Closed-form 2x2 inverse: much cheaper than np.linalg.solve for tiny batches.
        a = gram[..., 0, 0] + mu2
        b = gram[..., 0, 1]
        d = gram[..., 1, 1] + mu2
        det = a * d - b * b
        inverse = np.stack((np.stack((d, -b), -1), np.stack((-b, a), -1)), -2) / det[..., None, None]
        return np.swapaxes(jacobian, -1, -2) @ inverse
    eye = np.eye(m)
    return np.swapaxes(np.linalg.solve(gram + mu2 * eye, jacobian), -1, -2)


def null_space_projector(jacobian: FloatArray, jacobian_pinv: FloatArray, lam: FloatArray | float = 1.0) -> FloatArray:
    """``I − λ J⁺ J``, batch ``(N, n, n)``; ``λ`` scalar or ``(N,)``."""
    n = jacobian.shape[-1]
    lam_arr = np.asarray(lam, dtype=np.float64)
    if lam_arr.ndim:
        lam_arr = lam_arr[..., None, None]
    return np.eye(n) - lam_arr * (jacobian_pinv @ jacobian)


def smooth_lambda(clearance: FloatArray, safety_distance: float, influence_distance: float) -> FloatArray:
    """1 below ``d_m``, 0 beyond ``d_i``, a half cosine between: continuous with continuous slope."""
    x = np.clip((clearance - safety_distance) / (influence_distance - safety_distance), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * x))


def end_effector_step(end_effector: FloatArray, goal: FloatArray, ee_speed: float,
                      waypoints: str = "exact") -> FloatArray:
    """The report's re-planned straight line: the next waypoint, at most ``ee_speed`` away, minus the present
    (``waypoints``: see ``ControllerConfig.ee_waypoints``)."""
    offset = goal - end_effector
    distance = np.sqrt(np.sum(offset * offset, axis=-1, keepdims=True))
    if waypoints == "exact":
        scale = np.minimum(1.0, ee_speed / np.maximum(distance, 1e-12))
    elif ee_speed > 0:
        n_poses = np.floor(distance / ee_speed) if waypoints == "intermediate" else distance / ee_speed
        scale = 1.0 / (n_poses + 1.0)
    else:
        scale = np.zeros_like(distance)
    return offset * scale


def limit_joint_speed(joint_velocity: FloatArray, max_joint_speed: float) -> FloatArray:
    """Scale each row so that ``max |q̇_i| <= max_joint_speed``, keeping its direction."""
    if not np.isfinite(max_joint_speed):
        return joint_velocity
    peak = np.max(np.abs(joint_velocity), axis=-1, keepdims=True)
    return joint_velocity * np.minimum(1.0, max_joint_speed / np.maximum(peak, 1e-300))


def _checked_points_table(n_links: int) -> tuple[NDArray[np.int64], FloatArray]:
    """(link, s) of the report's checked points: base, every joint, the end-effector and every link midpoint."""
    links = np.concatenate((np.arange(n_links), [n_links - 1], np.arange(n_links)))
    s = np.concatenate((np.zeros(n_links), [1.0], np.full(n_links, 0.5)))
    return links.astype(np.int64), s


def obstacle_normals(away: FloatArray, gap: FloatArray, direction: FloatArray) -> FloatArray:
    """Unit vectors from obstacle centres to critical points (``away``, of length ``gap``); where the point sits on
    the centre the normal is undefined and the link's left normal (of ``direction``) is used, so never NaN."""
    fallback = np.stack((-direction[..., 1], direction[..., 0]), -1)
    fallback = fallback / np.linalg.norm(fallback, axis=-1, keepdims=True)
    return np.where((gap > 1e-9)[..., None], away / np.maximum(gap, 1e-9)[..., None], fallback)


def critical_points(
    joint_positions: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    active: NDArray[np.bool_],
    checked_points: str = "segments",
) -> tuple[CriticalPoints, FloatArray]:
    """Closest arm point to each obstacle, and the ``(N, n, K)`` exact link clearances.

    Inactive obstacles get clearance ``+inf``. Where the point coincides with the obstacle centre (normal
    undefined) the link's left normal is used, so the output never holds NaN.
    """
    n_batch, n_points, _ = joint_positions.shape
    n_links = n_points - 1
    s_all, distance_all = segment_closest_points(joint_positions, centers)
    link_clearances = np.where(active[:, None, :], distance_all - radii[:, None, :], np.inf)
    if checked_points == "segments":
        link = np.argmin(link_clearances, axis=1)  # (N, K)
        s = np.take_along_axis(s_all, link[:, None, :], axis=1)[:, 0, :]
    else:
        table_link, table_s = _checked_points_table(n_links)
        start = joint_positions[:, table_link, :]
        candidates = start + table_s[None, :, None] * (joint_positions[:, table_link + 1, :] - start)  # (N, P, 2)
        gaps = np.linalg.norm(candidates[:, :, None, :] - centers[:, None, :, :], axis=-1)  # (N, P, K)
        best = np.argmin(gaps, axis=1)  # (N, K)
        link = table_link[best]
        s = table_s[best]
    rows = np.arange(n_batch)[:, None]
    start = joint_positions[rows, link]  # (N, K, 2)
    direction = joint_positions[rows, link + 1] - start
    point = start + s[..., None] * direction
    away = point - centers
    gap = np.sqrt(np.sum(away * away, axis=-1))
    normal = obstacle_normals(away, gap, direction)
    clearance = np.where(active, gap - radii, np.inf)
    return CriticalPoints(link, s, point, clearance, normal), link_clearances


def critical_points_every_link(
    joint_positions: FloatArray, centers: FloatArray, radii: FloatArray, active: NDArray[np.bool_]
) -> tuple[CriticalPoints, FloatArray]:
    """Each link's closest point to each obstacle, as ``n · K`` critical points ordered ``link * K + obstacle``.

    With one critical point per obstacle, a link that is not the closest one can swing into the obstacle during
    a step; giving every link near an obstacle its own avoiding task closes that gap.
    """
    n_batch, n_points, _ = joint_positions.shape
    n_links = n_points - 1
    n_obstacles = centers.shape[1]
    s_all, distance_all = segment_closest_points(joint_positions, centers)  # (N, n, K)
    link_clearances = np.where(active[:, None, :], distance_all - radii[:, None, :], np.inf)
    start = joint_positions[:, :-1, None, :]
    direction = joint_positions[:, 1:, None, :] - start  # (N, n, 1, 2)
    point = start + s_all[..., None] * direction  # (N, n, K, 2)
    away = point - centers[:, None, :, :]
    gap = np.sqrt(np.sum(away * away, axis=-1))
    normal = obstacle_normals(away, gap, direction)
    link = np.broadcast_to(np.arange(n_links)[None, :, None], (n_batch, n_links, n_obstacles))
    m = n_links * n_obstacles
    crit = CriticalPoints(
        link.reshape(n_batch, m).astype(np.int64),
        s_all.reshape(n_batch, m),
        point.reshape(n_batch, m, 2),
        link_clearances.reshape(n_batch, m),
        normal.reshape(n_batch, m, 2),
    )
    return crit, link_clearances


# ----------------------------------------------------------------------------------------------------------
# The controller
# ----------------------------------------------------------------------------------------------------------


class NullSpaceController:
    """Obstacle-avoiding redundancy resolution for a :class:`~redundant_avoid_env.arm.PlanarArm`.

    Args:
        arm: the arm model.
        config: a :class:`ControllerConfig` (default: this project's tuned defaults);
            ``ControllerConfig.report(alpha)`` reproduces the report's controller.

    Call it with a batch ``q (N, n)``, ``goal (N, 2)``, obstacles ``centers (N, K, 2)``, ``radii (N, K)``,
    optionally ``velocities (N, K, 2)`` (per step) and ``active (N, K)``; or with unbatched arrays, in which case
    the output keeps a batch of one. Use :meth:`joint_velocity` for a single ``(n,)`` command.
    """

    def __init__(self, arm: PlanarArm, config: ControllerConfig | None = None) -> None:
        self.arm = arm
        self.config = config if config is not None else ControllerConfig()

    def __repr__(self) -> str:
        return f"NullSpaceController({self.arm!r}, {self.config!r})"

    def joint_velocity(self, q: ArrayLike, goal: ArrayLike, centers: ArrayLike, radii: ArrayLike,
                       velocities: ArrayLike | None = None) -> FloatArray:
        """Command ``(n,)`` for one configuration ``q (n,)``, ``goal (2,)``, ``centers (K, 2)``, ``radii (K,)``."""
        q_arr = self.arm.validate_q(q)
        centers_arr = np.asarray(centers, dtype=np.float64).reshape(1, -1, 2)
        radii_arr = np.asarray(radii, dtype=np.float64).reshape(1, -1)
        vel = None if velocities is None else np.asarray(velocities, dtype=np.float64).reshape(1, -1, 2)
        goal_arr = np.asarray(goal, dtype=np.float64).reshape(1, 2)
        return self(q_arr[None], goal_arr, centers_arr, radii_arr, vel).joint_velocity[0]

    def __call__(
        self,
        q: FloatArray,
        goal: FloatArray,
        centers: FloatArray,
        radii: FloatArray,
        velocities: FloatArray | None = None,
        active: NDArray[np.bool_] | None = None,
    ) -> ControllerOutput:
        if q.ndim == 1:
            q, goal, centers, radii = q[None], goal[None], centers[None], radii[None]
            velocities = None if velocities is None else velocities[None]
            active = None if active is None else active[None]
        if active is None:
            active = np.ones(radii.shape, dtype=bool)
        positions = joint_positions_batch(q, self.arm.link_lengths)
        return self.from_positions(positions, goal, centers, radii, velocities, active)

    def from_positions(
        self,
        positions: FloatArray,
        goal: FloatArray,
        centers: FloatArray,
        radii: FloatArray,
        velocities: FloatArray | None,
        active: NDArray[np.bool_],
    ) -> ControllerOutput:
        """The command for precomputed joint positions ``(N, n + 1, 2)`` (the env computes them anyway).

        The numpy reference of ``redundant_avoid_env.kernels.controller_rows`` (one row of it)."""
        cfg = self.config
        n_batch, n_points, _ = positions.shape
        n_joints = n_points - 1
        n_obstacles = centers.shape[1]
        rows = np.arange(n_batch)

        jacobian_ee = end_effector_jacobian_from_positions(positions)
        ee_step = end_effector_step(positions[:, -1], goal, cfg.ee_speed, cfg.ee_waypoints)
        jacobian_ee_pinv = damped_pseudo_inverse(jacobian_ee, cfg.damping)
        ee_velocity = (jacobian_ee_pinv @ ee_step[..., None])[..., 0]  # (N, n)

        if cfg.checked_points == "every_link":
            crit, link_clearances = critical_points_every_link(positions, centers, radii, active)
            task_obstacle = np.tile(np.arange(n_obstacles), n_joints)  # task p = link * K + obstacle
        else:
            crit, link_clearances = critical_points(positions, centers, radii, active, cfg.checked_points)
            task_obstacle = np.arange(n_obstacles)
        task_velocities = None if velocities is None else velocities[:, task_obstacle]
        n_tasks = task_obstacle.shape[0]

        # `weights` fade each obstacle's rows in and out (in [0, 1]); `priorities` are the λ_k of eq. 8.
        if cfg.lambda_mode == "smooth":
            weights = smooth_lambda(crit.clearance, cfg.safety_distance, cfg.influence_distance)
            priorities = weights
        else:
            weights = (crit.clearance <= cfg.influence_distance).astype(np.float64)
            priorities = cfg.alpha * weights
        is_near = weights > 0  # (N, K)
        if n_tasks:
            most_critical = np.argmin(crit.clearance, axis=1)
            lam = np.max(priorities, axis=1)
        else:
            most_critical = np.zeros(n_batch, dtype=np.int64)
            lam = np.zeros(n_batch)
        any_near = np.any(is_near, axis=1)

        if not np.any(any_near):
            joint_velocity = ee_velocity
        else:
            speed = self._avoid_speed(crit, task_velocities, weights)  # (N, tasks)
            # Jacobians of the critical points, one per avoiding task: (N, tasks, 2, n).
            point_jac = point_jacobian_from_positions(
                np.repeat(positions, n_tasks, axis=0), crit.link.reshape(-1), crit.s.reshape(-1)
            ).reshape(n_batch, n_tasks, 2, n_joints)
            joint_velocity = self._combine(ee_step, ee_velocity, jacobian_ee, jacobian_ee_pinv, point_jac, crit.normal,
                                           speed, weights, priorities, lam)
            joint_velocity = np.where(any_near[:, None], joint_velocity, ee_velocity)

        joint_velocity = limit_joint_speed(joint_velocity, cfg.max_joint_speed)
        if n_tasks:
            critical_obstacle = np.where(any_near, task_obstacle[most_critical], -1)
            critical_link = np.where(any_near, crit.link[rows, most_critical], -1)
            critical_point = np.where(any_near[:, None], crit.point[rows, most_critical], positions[:, -1])
            avoid_direction = np.where(any_near[:, None], crit.normal[rows, most_critical], 0.0)
        else:
            critical_obstacle = critical_link = np.full(n_batch, -1, dtype=np.int64)
            critical_point = positions[:, -1].copy()
            avoid_direction = np.zeros((n_batch, 2))
        return ControllerOutput(joint_velocity, np.where(any_near, lam, 0.0), critical_obstacle, critical_link,
                                critical_point, avoid_direction, link_clearances)

    def _avoid_speed(self, crit: CriticalPoints, velocities: FloatArray | None, weights: FloatArray) -> FloatArray:
        cfg = self.config
        if cfg.avoid_speed_mode == "constant":
            speed = np.full(crit.clearance.shape, cfg.avoid_speed)
        else:
            # Velocity damper: approach allowed at a rate that vanishes at d_m, push-out growing inside it.
            speed = np.minimum(cfg.avoid_gain * (cfg.safety_distance - crit.clearance), cfg.max_avoid_speed)
        if cfg.obstacle_feedforward and velocities is not None:
            # A moving obstacle approaching the point at speed u along the normal must be out-run by u.
            approach = np.sum(velocities * crit.normal, axis=-1)
            speed = speed + weights * np.maximum(approach, 0.0)
        return np.where(np.isfinite(crit.clearance), speed, 0.0)

    def _combine(
        self,
        ee_step: FloatArray,
        ee_velocity: FloatArray,
        jacobian_ee: FloatArray,
        jacobian_ee_pinv: FloatArray,
        point_jac: FloatArray,
        normal: FloatArray,
        speed: FloatArray,
        weights: FloatArray,
        priorities: FloatArray,
        lam: FloatArray,
    ) -> FloatArray:
        cfg = self.config
        n_batch, n_obstacles, _, n_joints = point_jac.shape
        if cfg.avoid_task == "normal":
            task_jac = np.einsum("nkd,nkdj->nkj", normal, point_jac)  # (N, K, n): one row per obstacle
        else:
            task_jac = point_jac.reshape(n_batch, 2 * n_obstacles, n_joints)
        rows_per_obstacle = 1 if cfg.avoid_task == "normal" else 2
        row_weights = np.repeat(weights, rows_per_obstacle, axis=1)  # far obstacles fade out (damped pinv)

        if cfg.unilateral:
            # Normal speed of each critical point under the end-effector motion alone, and the target that
            # closes λ of its shortfall: t = u + λ (v − u)₊. At λ = 0 or u >= v the target is what the
            # end-effector motion does anyway, so the constraint changes nothing: no jump at the zone edge.
            point_velocity = np.einsum("nkdj,nj->nkd", point_jac, ee_velocity)
            normal_speed = np.einsum("nkd,nkd->nk", point_velocity, normal)
            shortfall = np.maximum(speed - normal_speed, 0.0)
            boost = priorities * shortfall
            if cfg.avoid_task == "normal":
                target = normal_speed + boost
            else:
                target = (point_velocity + boost[..., None] * normal).reshape(n_batch, 2 * n_obstacles)
            projector_weight: FloatArray | float = 1.0
            if cfg.priority == "ee_first":
                # Eq. 6 acts on top of the end-effector motion: only the shortfall goes through J_e's null space.
                if cfg.avoid_task == "normal":
                    target = boost
                else:
                    target = (boost[..., None] * normal).reshape(n_batch, 2 * n_obstacles)
        else:
            # An equality task never pulls toward the obstacle: the velocity damper's negative part (allowed
            # approach) only makes sense for the one-sided (unilateral) constraint.
            push = np.maximum(speed, 0.0)
            if cfg.avoid_task == "normal":
                target = push
            else:
                target = (push[..., None] * normal).reshape(n_batch, 2 * n_obstacles)
            projector_weight = lam

        weighted_jac = row_weights[..., None] * task_jac
        weighted_pinv = damped_pseudo_inverse(weighted_jac, cfg.damping)
        avoid_velocity = (weighted_pinv @ (row_weights * target)[..., None])[..., 0]
        if cfg.priority == "ee_first":
            projector = null_space_projector(jacobian_ee, jacobian_ee_pinv)
            return ee_velocity + (projector @ avoid_velocity[..., None])[..., 0]
        projector = null_space_projector(weighted_jac, weighted_pinv, projector_weight)
        if cfg.ee_in_null_space == "projected":
            # The report's eq. 8: the end-effector command projected into the avoiding task's null space.
            return avoid_velocity + (projector @ ee_velocity[..., None])[..., 0]
        # Task-priority proper (Nakamura): the best end-effector tracking the null space allows, so the arm
        # reconfigures around the obstacle instead of stalling in front of it.
        restricted = jacobian_ee @ projector  # (N, 2, n)
        residual = ee_step - (jacobian_ee @ avoid_velocity[..., None])[..., 0]
        return avoid_velocity + (damped_pseudo_inverse(restricted, cfg.damping) @ residual[..., None])[..., 0]
