"""The analytic baseline: velocity-level redundancy resolution with task priority (the report's eqs. 4–8).

With ``J_e`` the end-effector position Jacobian, ``ẋ_e`` the step along the re-planned straight line to the
goal, ``J_A`` the Jacobian of the *critical point* (the point of the arm closest to an obstacle) and ``ẋ_A``
its avoiding velocity, the default (obstacle avoidance first, eq. 8) is::

    q̇ = J_A⁺ ẋ_A + (I − λ J_A⁺ J_A) J_e⁺ ẋ_e

and the end-effector-first order (eq. 6), kept to reproduce the report's finding that it does worse, is::

    q̇ = J_e⁺ ẋ_e + (I − J_e⁺ J_e) J_A⁺ ẋ_A

What this module adds to the report (its "future work"), each a switch of :class:`ControllerConfig`:

* the critical point is the exact closest point of the link *segments* (not just joints and midpoints), or one
  per link and obstacle (``checked_points="every_link"``);
* the avoiding task is one-dimensional, along the obstacle normal ``n̂ᵀ J_A`` (Petrič & Žlajpah's reduced
  operational space), or the full 2-D point task as the report did;
* ``λ`` is a smooth function of clearance ``d``: 1 below ``d_m`` (``safety_distance``), 0 beyond ``d_i``
  (``influence_distance``), ``½(1 + cos(π (d − d_m)/(d_i − d_m)))`` between — or the report's constant ``α``;
* the avoiding speed grows as clearance shrinks — a velocity damper ``v(d) = min(k (d_m − d), v_max)``: the
  critical point may approach at a rate that vanishes at ``d_m`` and is pushed out faster the deeper inside it
  is — plus the obstacle's approach speed along the normal for moving obstacles; or the report's constant step;
* *unilateral* avoidance: the avoiding task only acts when the end-effector motion alone would not move the
  critical point away at ``v``. It then is eq. 8 with ``ẋ_A = λ v`` applied to the shortfall, which is
  continuous in ``d`` (no jump when an obstacle enters or leaves the influence zone) and leaves tangential
  motion free, so the arm slides around obstacles instead of being pinned;
* damped least-squares pseudo-inverses (the arm is singular when stretched) and a joint-speed limit;
* several obstacles: every obstacle contributes a row to ``J_A`` weighted by its own ``λ_k``, so rows fade in and
  out smoothly.

Every function works on a batch (leading dimension ``N``); :class:`NullSpaceController` is batched and also
accepts a single configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import kernels, validation
from .arm import (
    FloatArray,
    PlanarArm,
    end_effector_jacobian_from_positions,
    joint_positions_batch,
    point_jacobian_from_positions,
    segment_closest_points,
)

_PRIORITIES = ("avoid_first", "ee_first")
_AVOID_TASKS = ("normal", "full")
_LAMBDA_MODES = ("smooth", "constant")
_SPEED_MODES = ("proximity", "constant")
_CHECKED_POINTS = ("segments", "every_link", "joints_and_midpoints")
_EE_IN_NULL_SPACE = ("optimal", "projected")


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of :class:`NullSpaceController`. Distances are clearances (to the obstacle surface).

    | field | meaning | default |
    |---|---|---|
    | ``priority`` | ``"avoid_first"`` (eq. 8) or ``"ee_first"`` (eq. 6) | ``"avoid_first"`` |
    | ``avoid_task`` | ``"normal"`` (1-DOF ``n̂ᵀJ_A``) or ``"full"`` (2-D ``J_A``) | ``"normal"`` |
    | ``lambda_mode`` | ``"smooth"`` (cosine in clearance) or ``"constant"`` (``alpha`` when active) | ``"smooth"`` |
    | ``alpha`` | constant ``λ`` for ``lambda_mode="constant"``; the report used 0.05 … 3 | 1.0 |
    | ``avoid_speed_mode`` | ``"proximity"`` (grows as clearance shrinks) or ``"constant"`` | ``"proximity"`` |
    | ``avoid_speed`` | constant avoiding step per step (``avoid_speed_mode="constant"``) | 0.2 |
    | ``avoid_gain`` | ``k`` of the proximity speed ``v(d) = min(k (d_m − d), max_avoid_speed)`` | 0.5 |
    | ``max_avoid_speed`` | cap of the proximity avoiding speed | 0.6 |
    | ``obstacle_feedforward`` | add the obstacle's approach speed along the normal | ``True`` |
    | ``unilateral`` | act only on the shortfall of the end-effector motion (see module doc) | ``True`` |
    | ``safety_distance`` | ``d_m``: clearance below which ``λ = 1`` | 0.4 |
    | ``influence_distance`` | ``d_i``: clearance beyond which an obstacle is ignored | 1.5 |
    | ``ee_speed`` | end-effector step along the straight line to the goal, per step | 0.5 |
    | ``damping`` | damped least-squares ``μ`` (0: exact Moore–Penrose via SVD, as the report) | 0.05 |
    | ``max_joint_speed`` | limit of ``max_i |q̇_i|`` per step (direction kept); ``inf``: none | 0.2 |
    | ``checked_points`` | ``"segments"``, ``"every_link"`` or ``"joints_and_midpoints"`` (below) | ``"segments"`` |
    | ``ee_in_null_space`` | ``"projected"`` ``N J_e⁺ ẋ_e`` (eq. 8) or ``"optimal"`` ``(J_e N)⁺`` | ``"projected"`` |

    Critical points (``checked_points``): ``"segments"`` takes the arm's single closest point per obstacle
    (exact point–segment distance); ``"every_link"`` gives each link its own critical point per obstacle
    (``n · K`` avoiding tasks), so that a link which is not the closest cannot swing into the obstacle during a
    step — measured on the default moving-obstacle env (3000 episodes) it cuts collisions from 1.1 % to 0.1 %,
    but the extra equality rows also pin links that need not move, and the arm stalls in ``arm_blocked``, so it
    is not the default; ``"joints_and_midpoints"`` is the report's set of checked points.
    """

    priority: Literal["avoid_first", "ee_first"] = "avoid_first"
    avoid_task: Literal["normal", "full"] = "normal"
    lambda_mode: Literal["smooth", "constant"] = "smooth"
    alpha: float = 1.0
    avoid_speed_mode: Literal["proximity", "constant"] = "proximity"
    avoid_speed: float = 0.2
    avoid_gain: float = 0.5
    max_avoid_speed: float = 0.6
    obstacle_feedforward: bool = True
    unilateral: bool = True
    safety_distance: float = 0.4
    influence_distance: float = 1.5
    ee_speed: float = 0.5
    damping: float = 0.05
    max_joint_speed: float = 0.2
    checked_points: Literal["segments", "every_link", "joints_and_midpoints"] = "segments"
    ee_in_null_space: Literal["optimal", "projected"] = "projected"

    def __post_init__(self) -> None:
        # Real numbers and bools only ("0.5", True, 1j refused), and damping 0 or in [1e-3, 1e3] (no NaN solve).
        validation.check_controller_numbers(
            self, ("alpha", "avoid_speed", "avoid_gain", "max_avoid_speed", "safety_distance", "influence_distance",
                   "ee_speed", "damping", "max_joint_speed"), ("obstacle_feedforward", "unilateral"))
        choices = {
            "priority": _PRIORITIES,
            "avoid_task": _AVOID_TASKS,
            "lambda_mode": _LAMBDA_MODES,
            "avoid_speed_mode": _SPEED_MODES,
            "checked_points": _CHECKED_POINTS,
            "ee_in_null_space": _EE_IN_NULL_SPACE,
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        for name in ("alpha", "avoid_speed", "avoid_gain", "max_avoid_speed", "ee_speed", "damping", "safety_distance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not (np.isfinite(self.influence_distance) and self.influence_distance > self.safety_distance):
            raise ValueError(
                f"influence_distance must be finite and > safety_distance ({self.safety_distance}), "
                f"got {self.influence_distance!r}"
            )
        if not (self.max_joint_speed > 0):  # inf is allowed: no limit
            raise ValueError(f"max_joint_speed must be > 0 (inf for no limit), got {self.max_joint_speed!r}")

    @classmethod
    def report(
        cls, alpha: float = 1.0, trigger_distance: float = 1.2, obstacle_radius: float = 0.5
    ) -> ControllerConfig:
        """The report notebook's controller: eq. 8 with constant ``λ = alpha``, a constant avoiding step of 0.2
        away from the obstacle for the closest joint or link midpoint, triggered when that point is within
        ``trigger_distance`` of the obstacle *centre*; plain pseudo-inverses, no joint-speed limit."""
        return cls(
            priority="avoid_first",
            avoid_task="full",
            lambda_mode="constant",
            alpha=alpha,
            avoid_speed_mode="constant",
            avoid_speed=0.2,
            obstacle_feedforward=False,
            unilateral=False,
            safety_distance=0.0,
            influence_distance=max(trigger_distance - obstacle_radius, 1e-9),
            ee_speed=0.5,
            damping=0.0,
            max_joint_speed=np.inf,
            checked_points="joints_and_midpoints",
            ee_in_null_space="projected",
        )

    def with_(self, **changes: object) -> ControllerConfig:
        """A copy with some fields changed (validated). Unknown names raise ``ValueError``."""
        known = {f.name for f in fields(self)}
        unknown = set(changes) - known
        if unknown:
            raise ValueError(f"unknown controller settings {sorted(unknown)}; known: {sorted(known)}")
        return replace(self, **changes)  # type: ignore[arg-type]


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


def end_effector_step(end_effector: FloatArray, goal: FloatArray, ee_speed: float) -> FloatArray:
    """The report's re-planned straight line: the next waypoint, at most ``ee_speed`` away, minus the present."""
    offset = goal - end_effector
    distance = np.sqrt(np.sum(offset * offset, axis=-1, keepdims=True))
    scale = np.minimum(1.0, ee_speed / np.maximum(distance, 1e-12))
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

        With the ``numba`` backend (:mod:`.kernels`; ``REDUNDANT_AVOID_BACKEND``) a compiled kernel computes the same
        numbers; what follows is the numpy reference, also the fallback for what the kernels leave out."""
        if kernels.get_backend() == "numba":
            fast = kernels.controller_output(self.config, positions, goal, centers, radii, velocities, active)
            if fast is not None:
                return ControllerOutput(*fast)
        cfg = self.config
        n_batch, n_points, _ = positions.shape
        n_joints = n_points - 1
        n_obstacles = centers.shape[1]
        rows = np.arange(n_batch)

        jacobian_ee = end_effector_jacobian_from_positions(positions)
        ee_step = end_effector_step(positions[:, -1], goal, cfg.ee_speed)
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
