"""The ``drift`` protocol (difficulty level 3): a trap on the route and slow obstacles drifting across the routes.

Why this design. Level 1's static obstacle in the way defeats every *local* method (the controller and the shield
stall in front of it: a global choice of side is needed) but needs no prediction; level 2's fast movers need
prediction but pass by, so a local method that waits (the shield) solves it. Here:

* obstacle 0, the **trap**, is placed by one of the trap rules (between base and goal, on the end-effector's
  straight path, or across the arm's bend; :data:`~.scenarios.TRAP_PLACEMENTS`), radius 0.5–1.0, and moves
  slowly in a random direction;
* the others, the **drifters**, are each placed on a route line of their own (a trap rule drawn afresh), offset
  from it to one side, and head *across* that line (towards and past it, within ``heading_spread``) at a slow
  speed, so a route that is open at the start closes during the episode, and one that is closed opens only
  after longer than the arm needs;
* every speed is in ``speed_range`` (default 0.01–0.03 per step): in the 40–60 steps an episode needs, an
  obstacle moves about one radius, so waiting does not clear the way (at 0.02 per step a radius-0.5 obstacle
  takes 50 steps to move its own diameter), while a snapshot of the obstacles is wrong by that much.

Draws come from the generator's ``next_double`` in a fixed order (compiled,
:func:`~redundant_avoid_env.kernels.drift.sample_drift_rows`), so an episode depends only on the seed. The filter is
``strict``'s: goal reachable with a margin, goal and base clear, every link clear at the start by ``start_clearance``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .. import validation
from ..arm import FloatArray, PlanarArm
from ..kernels import drift as kernels
from ..kernels.drift import (
    D_BASE_CLEARANCE,
    D_DRIFT_OFFSET,
    D_GOAL_CLEARANCE,
    D_GOAL_DISTANCE_HIGH,
    D_GOAL_DISTANCE_LOW,
    D_GOAL_MARGIN,
    D_HEADING_SPREAD,
    D_INNER_REACH,
    D_LATERAL_OFFSET,
    D_MAX_ATTEMPTS,
    D_RADIUS,
    D_REACH,
    D_SPEED_HIGH,
    D_SPEED_LOW,
    D_START_CLEARANCE,
    D_TRAP_RADIUS_HIGH,
    D_TRAP_RADIUS_LOW,
    D_TRAP_SPEED_HIGH,
    D_TRAP_SPEED_LOW,
    N_DRIFT_PARAMS,
)
from .base import Instance, Pins, SampledScenario, ScenarioSettings
from .strict import bit_generator_addresses

__all__ = ["DRIFT", "DRIFT_SPEED_RANGE", "DriftSampling", "DriftScenario", "drift_sampling", "sample_drift_arrays",
           "sample_drift_instance"]

#: The obstacle speeds of level 3, per step.
DRIFT_SPEED_RANGE = (0.01, 0.03)


@dataclass(frozen=True)
class DriftSampling:
    """Settings of the ``drift`` protocol (lengths in world units, speeds per step).

    | field | meaning | default |
    |---|---|---|
    | ``n_obstacles`` | obstacles per episode: the trap and ``n_obstacles - 1`` drifters | 3 |
    | ``trap_radius_range`` | the trap's radius, uniform | (0.5, 1.0) |
    | ``radius`` | the drifters' radius | 0.5 |
    | ``goal_distance_range`` | goal distance from the base, uniform | (4.0, 10.5) |
    | ``lateral_offset`` | the trap's centre is up to this far off its route line | 0.5 |
    | ``drift_offset`` | a drifter's centre is up to this far off its route line, on a random side | 1.0 |
    | ``speed_range`` | the drifters' speed, uniform | (0.01, 0.03) |
    | ``trap_speed_range`` | the trap's speed, uniform (random heading) | (0.01, 0.03) |
    | ``heading_spread`` | a drifter heads across its line within this angle (rad) of the perpendicular | 0.5 |
    | ``goal_margin`` | goal at least this far inside the reach | 0.5 |
    | ``start_clearance`` | every link this far from every obstacle at the start | 0.5 |
    | ``goal_clearance`` / ``base_clearance`` | goal / base this far from every obstacle surface | 0.5 / 0.5 |
    """

    n_obstacles: int = 3
    trap_radius_range: tuple[float, float] = (0.5, 1.0)
    radius: float = 0.5
    goal_distance_range: tuple[float, float] = (4.0, 10.5)
    lateral_offset: float = 0.5
    drift_offset: float = 1.0
    speed_range: tuple[float, float] = DRIFT_SPEED_RANGE
    trap_speed_range: tuple[float, float] = DRIFT_SPEED_RANGE
    heading_spread: float = 0.5
    goal_margin: float = 0.5
    start_clearance: float = 0.5
    goal_clearance: float = 0.5
    base_clearance: float = 0.5
    max_attempts: int = field(default=10_000, repr=False)

    def __post_init__(self) -> None:
        validation.integer_in_range("n_obstacles", self.n_obstacles, 1, 8)
        validation.ordered_pair("trap_radius_range", self.trap_radius_range, 0.0, 3.0, low_inclusive=False)
        validation.ordered_pair("goal_distance_range", self.goal_distance_range, 0.0)
        validation.ordered_pair("speed_range", self.speed_range, 0.0, 1.0)
        validation.ordered_pair("trap_speed_range", self.trap_speed_range, 0.0, 1.0)
        validation.number_in_range("radius", self.radius, 0.0, 3.0)
        validation.number_in_range("heading_spread", self.heading_spread, 0.0, math.pi / 2, low_inclusive=True)
        validation.integer_in_range("max_attempts", self.max_attempts, 1)
        for name in ("lateral_offset", "drift_offset", "goal_margin", "start_clearance", "goal_clearance",
                     "base_clearance"):
            validation.number_in_range(name, getattr(self, name), 0.0, low_inclusive=True)

    def params(self, arm: PlanarArm) -> FloatArray:
        """The kernel's ``(N_DRIFT_PARAMS,)`` array of these settings on ``arm``."""
        s = np.zeros(N_DRIFT_PARAMS)
        s[D_GOAL_DISTANCE_LOW], s[D_GOAL_DISTANCE_HIGH] = self.goal_distance_range
        s[D_TRAP_RADIUS_LOW], s[D_TRAP_RADIUS_HIGH] = self.trap_radius_range
        s[D_RADIUS] = self.radius
        s[D_LATERAL_OFFSET] = self.lateral_offset
        s[D_DRIFT_OFFSET] = self.drift_offset
        s[D_SPEED_LOW], s[D_SPEED_HIGH] = self.speed_range
        s[D_TRAP_SPEED_LOW], s[D_TRAP_SPEED_HIGH] = self.trap_speed_range
        s[D_HEADING_SPREAD] = self.heading_spread
        s[D_GOAL_MARGIN] = self.goal_margin
        s[D_START_CLEARANCE] = self.start_clearance
        s[D_GOAL_CLEARANCE] = self.goal_clearance
        s[D_BASE_CLEARANCE] = self.base_clearance
        s[D_REACH] = arm.reach
        s[D_INNER_REACH] = arm.inner_reach
        s[D_MAX_ATTEMPTS] = self.max_attempts
        return s


def sample_drift_arrays(bit_generators: NDArray[np.uint64], arm: PlanarArm, sampling: DriftSampling
                        ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """One ``drift`` instance per row of ``bit_generators``: ``q0 (R, n)``, ``goal (R, 2)``, ``centers (R, K, 2)``,
    ``velocities (R, K, 2)``, ``radii (R, K)`` and the rejected draws ``(R,)``."""
    r, n, k = bit_generators.shape[0], arm.n_joints, sampling.n_obstacles
    q0, goal, centers, velocities = np.empty((r, n)), np.empty((r, 2)), np.empty((r, k, 2)), np.empty((r, k, 2))
    radii, rejected = np.empty((r, k)), np.empty(r, dtype=np.int64)
    failed = kernels.sample_drift_rows(bit_generators, np.ascontiguousarray(arm.link_lengths, dtype=np.float64),
                               sampling.params(arm), q0, goal, centers, velocities, radii, rejected)
    if failed >= 0:
        raise RuntimeError(f"no feasible drift instance in {sampling.max_attempts} draws ({sampling!r})")
    return q0, goal, centers, velocities, radii, rejected


def sample_drift_instance(rng: np.random.Generator, arm: PlanarArm, sampling: DriftSampling | None = None
                          ) -> tuple[Instance, int]:
    """One feasible ``drift`` instance (unbatched; level 3) drawn from ``rng``, and how many draws were rejected."""
    sampling = sampling or DriftSampling()
    q0, goal, centers, velocities, radii, rejected = sample_drift_arrays(bit_generator_addresses([rng]), arm,
                                                                         sampling)
    return Instance(q0[0], goal[0], centers[0], velocities[0], radii[0], name="drift"), int(rejected[0])


def drift_sampling(settings: ScenarioSettings) -> DriftSampling:
    """The env's ``drift`` sampling: the defaults with its ``n_obstacles``, its ``obstacle_radius`` for the drifters
    and its ``obstacle_speed_range`` for every obstacle (the trap's too)."""
    speed = tuple(settings.obstacle_speed_range)
    return DriftSampling(n_obstacles=settings.n_obstacles, radius=settings.obstacle_radius, speed_range=speed,
                         trap_speed_range=speed)


@dataclass(frozen=True)
class DriftScenario(SampledScenario):
    """``drift``: :func:`sample_drift_instance` with the env's obstacles; compiled for the vector env."""

    compiled: ClassVar[bool] = True

    def check(self, settings: ScenarioSettings) -> None:
        sampling = drift_sampling(settings)  # ValueError naming a setting out of range
        # Centres lie within reach plus an offset: moving obstacles must start inside the box they bounce in.
        extent = settings.arm.reach + max(sampling.lateral_offset, sampling.drift_offset) + max(
            sampling.trap_radius_range[1], sampling.radius)
        if settings.obstacle_speed_range[1] > 0 and settings.workspace_half_width < extent:
            raise ValueError(f"workspace_half_width must be >= {extent:g} for the drift scenario's moving obstacles "
                             f"(reach + offset + radius), got {settings.workspace_half_width:g}")

    def check_reset(self, settings: ScenarioSettings, pins: Pins, start_pinned: bool) -> None:
        try:
            self.check(settings)
        except ValueError as error:
            raise ValueError(f"options['scenario']={self.name!r}: {error}") from None

    def sample(self, rng: np.random.Generator, settings: ScenarioSettings, pins: Pins) -> tuple[Instance, int]:
        return sample_drift_instance(rng, settings.arm, drift_sampling(settings))

    def sample_rows(self, addresses: np.ndarray, settings: ScenarioSettings) -> tuple[np.ndarray, ...]:
        return sample_drift_arrays(addresses, settings.arm, drift_sampling(settings))


DRIFT = DriftScenario("drift", "level 3: a slow trap on the route, slow drifters across the routes", min_obstacles=1,
                      moving=True)
