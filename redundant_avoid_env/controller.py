"""The analytic baseline: velocity-level redundancy resolution with task priority (the report's eqs. 4–8).

With ``J_e`` the end-effector position Jacobian, ``ẋ_e`` the step along the re-planned straight line to the
goal, ``J_A`` the Jacobian of the *critical point* and ``ẋ_A`` its avoiding velocity, the default (obstacle
avoidance first, eq. 8) is ``q̇ = J_A⁺ ẋ_A + (I − λ J_A⁺ J_A) J_e⁺ ẋ_e``; the end-effector-first order (eq. 6) is
``q̇ = J_e⁺ ẋ_e + (I − J_e⁺ J_e) J_A⁺ ẋ_A``. The report's future work (exact critical points on the segments, the
1-D normal task, a smooth ``λ``, a velocity damper, unilateral avoidance, damped pseudo-inverses, a joint-speed
limit, several obstacles) is a switch each of :class:`ControllerConfig`; the README ("The controller") compares
them against the report's settings.

The maths is written once, as the compiled row functions of :mod:`.kernels`; this module holds the settings and
the batched front ends. :class:`NullSpaceController` is batched and also accepts a single configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import kernels, validation
from .arm import FloatArray, PlanarArm, joint_positions_batch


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
    | ``ee_waypoints`` | ``"exact"``, ``"intermediate"`` or ``"intermediate_unrounded"`` (below) | ``"exact"`` |

    End-effector step (``ee_waypoints``; ``v = ee_speed``, ``d`` the distance to the goal): ``"exact"`` steps
    ``min(v, d)``; the report's notebook, read as the first of ``N`` intermediate poses of the line, steps
    ``d / (N + 1)`` with ``N = ⌊d / v⌋`` (``"intermediate"``) or ``N = d / v`` (``"intermediate_unrounded"``).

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
    ee_waypoints: Literal["exact", "intermediate", "intermediate_unrounded"] = "exact"

    def __post_init__(self) -> None:
        # Real numbers and bools only ("0.5", True, 1j refused), and damping 0 or in [1e-3, 1e3] (no NaN solve).
        validation.check_controller_numbers(
            self, ("alpha", "avoid_speed", "avoid_gain", "max_avoid_speed", "safety_distance", "influence_distance",
                   "ee_speed", "damping", "max_joint_speed"), ("obstacle_feedforward", "unilateral"))
        for name, codes in kernels.CODES.items():  # the option values are the kernels' codes
            if getattr(self, name) not in tuple(codes):
                raise ValueError(f"{name} must be one of {tuple(codes)}, got {getattr(self, name)!r}")
        for name in ("alpha", "avoid_speed", "avoid_gain", "max_avoid_speed", "ee_speed", "damping", "safety_distance"):
            validation.number_in_range(name, getattr(self, name), 0.0, low_inclusive=True)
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


def _f64(x: object) -> FloatArray:
    """C-contiguous, writeable float64 (one compiled signature per kernel: numba types read-only arrays apart)."""
    array = np.ascontiguousarray(x, dtype=np.float64)
    return array if array.flags.writeable else array.copy()


def critical_points(
    joint_positions: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    active: NDArray[np.bool_],
    checked_points: str = "segments",
) -> tuple[CriticalPoints, FloatArray]:
    """Closest arm point to each obstacle (``checked_points`` as in :class:`ControllerConfig`; ``"every_link"``:
    each link's own, ``n · K`` points ordered ``link * K + obstacle``), and the ``(N, n, K)`` exact link
    clearances (:func:`.kernels.critical_points`).

    Inactive obstacles get clearance ``+inf``. Where the point coincides with the obstacle centre (normal
    undefined) the link's left normal is used, so the output never holds NaN.
    """
    if checked_points not in kernels.CODES["checked_points"]:
        raise ValueError(f"checked_points must be one of {tuple(kernels.CODES['checked_points'])}, "
                         f"got {checked_points!r}")
    positions, centers, radii = _f64(joint_positions), _f64(centers), _f64(radii)
    active = np.array(active, dtype=np.bool_)
    n_batch, n_points, _ = positions.shape
    n_tasks = centers.shape[1] * ((n_points - 1) if checked_points == "every_link" else 1)
    link = np.empty((n_batch, n_tasks), dtype=np.int64)
    s, clearance = np.empty((n_batch, n_tasks)), np.empty((n_batch, n_tasks))
    point, normal = np.empty((n_batch, n_tasks, 2)), np.empty((n_batch, n_tasks, 2))
    link_clearances = np.empty((n_batch, n_points - 1, centers.shape[1]))
    kernels.critical_points_batch(positions, centers, radii, active, kernels.CODES["checked_points"][checked_points],
                                  link, s, point, clearance, normal, link_clearances)
    return CriticalPoints(link, s, point, clearance, normal), link_clearances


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
        self._params: tuple[ControllerConfig, FloatArray] | None = None

    def __repr__(self) -> str:
        return f"NullSpaceController({self.arm!r}, {self.config!r})"

    @property
    def params(self) -> FloatArray:
        """:attr:`config` as the kernels' parameter array."""
        if self._params is None or self._params[0] is not self.config:
            self._params = (self.config, kernels.controller_params(self.config))
        return self._params[1]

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
        """The command for precomputed joint positions ``(N, n + 1, 2)`` (:func:`.kernels.controller_batch`)."""
        positions = _f64(positions)
        n_batch, n_points, _ = positions.shape
        k_obs = np.shape(centers)[1]
        goal = _f64(np.broadcast_to(goal, (n_batch, 2)))
        centers = _f64(np.broadcast_to(centers, (n_batch, k_obs, 2)))
        radii = _f64(np.broadcast_to(radii, (n_batch, k_obs)))
        active = np.array(np.broadcast_to(active, (n_batch, k_obs)), dtype=np.bool_)
        has_velocities = velocities is not None
        velocities = (_f64(np.broadcast_to(velocities, (n_batch, k_obs, 2))) if has_velocities
                      else np.zeros((n_batch, k_obs, 2)))
        n = n_points - 1
        out = ControllerOutput(np.empty((n_batch, n)), np.empty(n_batch), np.empty(n_batch, dtype=np.int64),
                               np.empty(n_batch, dtype=np.int64), np.empty((n_batch, 2)), np.empty((n_batch, 2)),
                               np.empty((n_batch, n, k_obs)))
        kernels.controller_batch(positions, goal, centers, radii, velocities, has_velocities, active, self.params,
                                 *out)
        return out
