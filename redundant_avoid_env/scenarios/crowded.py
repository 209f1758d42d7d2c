"""The ``crowded`` protocol (difficulty level 2): several moving obstacles, every one of them placed in the way."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..arm import PlanarArm
from .base import Instance, Pins, SampledScenario, ScenarioSettings
from .strict import StrictSampling, _is_feasible_one
from .trap import TrapSampling, _trap_candidate

#: Fewest obstacles of a ``crowded`` instance.
CROWDED_MIN_OBSTACLES = 3
#: The obstacle speeds of level 2, per step.
CROWDED_SPEED_RANGE = (0.05, 0.3)
#: Start clearance of a ``crowded`` instance: an obstacle at 0.3 per step must not be a collision in the first
#: steps whatever the arm does.
CROWDED_START_CLEARANCE = 1.0


def crowded_sampling(n_obstacles: int = CROWDED_MIN_OBSTACLES, other_radius: float = 0.5,
                     speed_range: tuple[float, float] = CROWDED_SPEED_RANGE) -> TrapSampling:
    """The :class:`TrapSampling` of the ``crowded`` scenario: the trap rules for every obstacle and the start
    clearance :data:`CROWDED_START_CLEARANCE`."""
    return TrapSampling(n_obstacles=n_obstacles, other_radius=other_radius, speed_range=speed_range,
                        filter=StrictSampling(start_clearance=CROWDED_START_CLEARANCE))


def _check_crowded(sampling: TrapSampling) -> None:
    if sampling.n_obstacles < CROWDED_MIN_OBSTACLES:
        raise ValueError(f"n_obstacles must be >= {CROWDED_MIN_OBSTACLES} for the crowded scenario, got "
                         f"{sampling.n_obstacles}")
    if sampling.speed_range[0] <= 0.0:
        raise ValueError(f"speed_range must have lo > 0 for the crowded scenario (its obstacles move), got "
                         f"{sampling.speed_range!r}")


def _crowded_candidate(rng: np.random.Generator, arm: PlanarArm, sampling: TrapSampling) -> Instance:
    """One unfiltered ``crowded`` candidate (batch of one): each obstacle placed by a trap rule of its own (the
    first with a radius from ``radius_range``, the others ``other_radius``), each moving in a random direction at
    a speed from ``speed_range``."""
    single = dataclasses.replace(sampling, n_obstacles=1)
    first, _ = _trap_candidate(rng, arm, single)
    q0, goal = first.q0[0], first.goal[0]
    centers, velocities, radii = [first.centers[0, 0]], [first.velocities[0, 0]], [first.radii[0, 0]]
    for _ in range(sampling.n_obstacles - 1):
        # The same start and goal: only the obstacle is drawn again (its placement, position, speed, heading).
        other, _ = _trap_candidate(rng, arm, single, q0=q0, goal=goal)
        centers.append(other.centers[0, 0])
        velocities.append(other.velocities[0, 0])
        radii.append(sampling.other_radius)
    return Instance(q0[None], goal[None], np.array(centers)[None], np.array(velocities)[None],
                    np.array(radii)[None], name="crowded")


def sample_crowded_instance(
    rng: np.random.Generator, arm: PlanarArm, sampling: TrapSampling | None = None
) -> tuple[Instance, int]:
    """One feasible ``crowded`` instance (unbatched; level 2) and how many infeasible draws were rejected.

    ``sampling`` defaults to :data:`CROWDED_MIN_OBSTACLES` obstacles at :data:`CROWDED_SPEED_RANGE`; it must
    have ``n_obstacles >= 3`` and moving obstacles (``ValueError`` before ``rng`` is touched). Filtered like
    ``trap``.
    """
    sampling = sampling or crowded_sampling()
    _check_crowded(sampling)
    for rejected in range(sampling.max_attempts):
        candidate = _crowded_candidate(rng, arm, sampling)
        if _is_feasible_one(arm, candidate, sampling.filter):
            return Instance(candidate.q0[0], candidate.goal[0], candidate.centers[0], candidate.velocities[0],
                            candidate.radii[0], name="crowded"), rejected
    raise RuntimeError(f"no feasible crowded instance in {sampling.max_attempts} draws ({sampling!r})")


@dataclass(frozen=True)
class CrowdedScenario(SampledScenario):
    """``crowded``: :func:`sample_crowded_instance` with the env's obstacles."""

    def sample(self, rng: np.random.Generator, settings: ScenarioSettings, pins: Pins) -> tuple[Instance, int]:
        return sample_crowded_instance(rng, settings.arm, crowded_sampling(
            settings.n_obstacles, settings.obstacle_radius, settings.obstacle_speed_range))


CROWDED = CrowdedScenario("crowded", "level 2: every obstacle in the way, all moving",
                          min_obstacles=CROWDED_MIN_OBSTACLES, moving=True)
