"""The ``trap`` protocol (difficulty level 1): the first obstacle *in the way*, the others uniform as in ``strict``.

``trap`` keeps its obstacles static; ``trap_moving`` moves them at the env's ``obstacle_speed_range``. Every
instance passes the ``strict`` filter (:func:`~.strict.is_feasible`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import validation
from ..arm import FloatArray, PlanarArm, joint_positions_batch
from .base import Instance, Pins, SampledScenario, ScenarioSettings
from .strict import StrictSampling, _is_feasible_one

#: How the ``trap`` protocol places its first obstacle (see the module docstring).
TRAP_PLACEMENTS = ("base_goal", "ee_path", "bend")


@dataclass(frozen=True)
class TrapSampling:
    """Settings of the ``trap`` protocol (lengths in world units, speeds per step).

    | field | meaning | default |
    |---|---|---|
    | ``n_obstacles`` | obstacles per episode; the first is in the way, the others uniform as in ``strict`` | 1 |
    | ``radius_range`` | radius of the obstacle in the way, uniform | (0.5, 1.0) |
    | ``other_radius`` | radius of the further obstacles | 0.5 |
    | ``goal_distance_range`` | goal distance from the base, uniform | (4.0, 10.5) |
    | ``lateral_offset`` | the obstacle centre is up to this far off its line | 0.5 |
    | ``speed_range`` | obstacle speed ``[lo, hi]`` per step; ``(0, 0)``: static | (0.0, 0.0) |
    | ``placements`` | rules to choose from, a subset of :data:`TRAP_PLACEMENTS` | all |
    | ``filter`` | the ``strict`` margins the instance must meet (:class:`StrictSampling`) | defaults |
    """

    n_obstacles: int = 1
    radius_range: tuple[float, float] = (0.5, 1.0)
    other_radius: float = 0.5
    goal_distance_range: tuple[float, float] = (4.0, 10.5)
    lateral_offset: float = 0.5
    speed_range: tuple[float, float] = (0.0, 0.0)
    placements: tuple[str, ...] = TRAP_PLACEMENTS
    filter: StrictSampling = field(default_factory=StrictSampling)
    max_attempts: int = field(default=10_000, repr=False)

    def __post_init__(self) -> None:
        validation.integer_in_range("n_obstacles", self.n_obstacles, 1, 16)
        validation.ordered_pair("radius_range", self.radius_range, 0.0, low_inclusive=False)
        validation.ordered_pair("goal_distance_range", self.goal_distance_range, 0.0)
        validation.ordered_pair("speed_range", self.speed_range, 0.0, 1.0)
        validation.number_in_range("lateral_offset", self.lateral_offset, 0.0, low_inclusive=True)
        validation.number_in_range("other_radius", self.other_radius, 0.0)
        bad = [p for p in self.placements if p not in TRAP_PLACEMENTS]
        if bad or not self.placements:
            raise ValueError(f"placements must be a non-empty subset of {TRAP_PLACEMENTS}, got {self.placements!r}")


def _trap_candidate(rng: np.random.Generator, arm: PlanarArm, sampling: TrapSampling,
                    q0: FloatArray | None = None, goal: FloatArray | None = None) -> tuple[Instance, str]:
    """One unfiltered trap candidate (batch of one, as :func:`_is_feasible_one` takes it) and its placement;
    ``q0`` and ``goal`` given: only the obstacles are drawn, around them."""
    n = arm.n_joints
    if q0 is None or goal is None:
        q0 = rng.uniform(-np.pi, np.pi, size=n)
        goal_angle = rng.uniform(-np.pi, np.pi)
        goal_distance = rng.uniform(*sampling.goal_distance_range)
        goal = goal_distance * np.array([np.cos(goal_angle), np.sin(goal_angle)])
    else:
        goal_distance = float(np.hypot(*goal))
    placement = sampling.placements[int(rng.integers(len(sampling.placements)))]
    fraction = rng.uniform(0.35, 0.75) if placement == "base_goal" else rng.uniform(0.3, 0.7)
    offset = rng.uniform(-sampling.lateral_offset, sampling.lateral_offset)
    positions = joint_positions_batch(q0[None], arm.link_lengths)[0]
    if placement == "base_goal":
        start, end = np.zeros(2), goal
    elif placement == "ee_path":
        start, end = positions[-1], goal
    else:  # bend: from the middle joint towards its foot on the base-goal line
        start = positions[n // 2]
        axis = goal / goal_distance
        end = axis * float(np.dot(start, axis))
    line = end - start
    length = float(np.hypot(*line))
    normal = np.array([-line[1], line[0]]) / length if length > 1e-9 else np.array([0.0, 0.0])
    center = start + fraction * line + offset * normal
    k = sampling.n_obstacles
    c = sampling.filter.coordinate_range
    centers = np.vstack((center[None], rng.uniform(-c, c, size=(k - 1, 2))))
    radii = np.concatenate(([rng.uniform(*sampling.radius_range)], np.full(k - 1, sampling.other_radius)))
    speed = rng.uniform(*sampling.speed_range, size=k)
    heading = rng.uniform(-np.pi, np.pi, size=k)
    velocities = np.stack((np.cos(heading), np.sin(heading)), axis=-1) * speed[:, None]
    candidate = Instance(q0[None], goal[None], centers[None], velocities[None], radii[None], name="trap")
    return candidate, placement


def sample_trap_instance(
    rng: np.random.Generator, arm: PlanarArm, sampling: TrapSampling | None = None
) -> tuple[Instance, int]:
    """One feasible ``trap`` instance (unbatched) and how many infeasible draws were rejected before it.

    Draws one candidate at a time from ``rng`` (the instance sequence depends only on the seed) and keeps it if it
    passes the ``strict`` filter of ``sampling.filter`` (:func:`is_feasible`).
    """
    sampling = sampling or TrapSampling()
    for rejected in range(sampling.max_attempts):
        candidate, _ = _trap_candidate(rng, arm, sampling)
        if _is_feasible_one(arm, candidate, sampling.filter):
            return Instance(candidate.q0[0], candidate.goal[0], candidate.centers[0], candidate.velocities[0],
                            candidate.radii[0], name="trap"), rejected
    raise RuntimeError(f"no feasible trap instance in {sampling.max_attempts} draws ({sampling!r})")



@dataclass(frozen=True)
class TrapScenario(SampledScenario):
    """``trap`` / ``trap_moving``: :func:`sample_trap_instance` with the env's obstacles (moving or static)."""

    def sample(self, rng: np.random.Generator, settings: ScenarioSettings, pins: Pins) -> tuple[Instance, int]:
        return sample_trap_instance(rng, settings.arm, TrapSampling(
            n_obstacles=settings.n_obstacles, other_radius=settings.obstacle_radius,
            speed_range=settings.obstacle_speed_range if self.moving else (0.0, 0.0)))


TRAP = TrapScenario("trap", "level 1: an obstacle in the way, static", min_obstacles=1, moving=False)
TRAP_MOVING = TrapScenario("trap_moving", "an obstacle in the way, moving at obstacle_speed_range",
                           min_obstacles=1, moving=True)
