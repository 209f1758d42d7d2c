"""The ``crowded`` protocol (difficulty level 2): several moving obstacles, every one of them placed in the way."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ..arm import FloatArray, PlanarArm
from ..kernels import crowded_sampler as k
from .base import Instance, Pins, SampledScenario, ScenarioSettings
from .strict import StrictSampling, bit_generator_addresses
from .trap import TrapSampling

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


def crowded_params(arm: PlanarArm, sampling: TrapSampling) -> FloatArray:
    """The kernel's ``(N_CROWDED_PARAMS,)`` settings of a ``crowded`` :class:`TrapSampling` on ``arm``."""
    filter_ = sampling.filter
    p = np.zeros(k.N_CROWDED_PARAMS)
    p[k.P_RADIUS_LOW], p[k.P_RADIUS_HIGH] = sampling.radius_range
    p[k.P_OTHER_RADIUS] = sampling.other_radius
    p[k.P_DISTANCE_LOW], p[k.P_DISTANCE_HIGH] = sampling.goal_distance_range
    p[k.P_LATERAL] = sampling.lateral_offset
    p[k.P_SPEED_LOW], p[k.P_SPEED_HIGH] = sampling.speed_range
    p[k.P_GOAL_MARGIN] = filter_.goal_margin
    p[k.P_START_CLEARANCE] = filter_.start_clearance
    p[k.P_GOAL_CLEARANCE] = filter_.goal_clearance
    p[k.P_BASE_CLEARANCE] = filter_.base_clearance
    p[k.P_REACH], p[k.P_INNER_REACH] = arm.reach, arm.inner_reach
    p[k.P_MAX_ATTEMPTS] = sampling.max_attempts
    return p


def sample_crowded_arrays(
    bit_generators: NDArray[np.uint64], arm: PlanarArm, sampling: TrapSampling
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """One feasible ``crowded`` instance per row of ``bit_generators`` (:func:`~.strict.bit_generator_addresses`),
    each drawn from its own generator as :func:`sample_crowded_instance` draws it: ``q0 (R, n)``, ``goal (R, 2)``,
    ``centers (R, K, 2)``, ``velocities (R, K, 2)``, ``radii (R, K)`` and the rejected draws ``(R,)``;
    ``RuntimeError`` if a row finds none in ``sampling.max_attempts`` draws."""
    r, n, n_obstacles = bit_generators.shape[0], arm.n_joints, sampling.n_obstacles
    q0, goal = np.empty((r, n)), np.empty((r, 2))
    centers, velocities = np.empty((r, n_obstacles, 2)), np.empty((r, n_obstacles, 2))
    radii, rejected = np.empty((r, n_obstacles)), np.empty(r, dtype=np.int64)
    placements = np.array([k.PLACEMENT_CODES[name] for name in sampling.placements], dtype=np.int64)
    failed = k.sample_crowded_rows(bit_generators, np.ascontiguousarray(arm.link_lengths, dtype=np.float64),
                                   placements, crowded_params(arm, sampling), q0, goal, centers, velocities, radii,
                                   rejected)
    if failed >= 0:
        raise RuntimeError(f"no feasible crowded instance in {sampling.max_attempts} draws ({sampling!r})")
    return q0, goal, centers, velocities, radii, rejected


def sample_crowded_instance(
    rng: np.random.Generator, arm: PlanarArm, sampling: TrapSampling | None = None
) -> tuple[Instance, int]:
    """One feasible ``crowded`` instance (unbatched; level 2) and how many infeasible draws were rejected.

    ``sampling`` defaults to :data:`CROWDED_MIN_OBSTACLES` obstacles at :data:`CROWDED_SPEED_RANGE`; it must
    have ``n_obstacles >= 3`` and moving obstacles (``ValueError`` before ``rng`` is touched). Filtered like
    ``trap``. Per candidate, obstacle by obstacle, each placed by a trap rule of its own around the same start and
    goal (the first with a radius from ``radius_range``, the others ``other_radius``), each moving in a random
    direction at a speed from ``speed_range``; compiled (:mod:`~redundant_avoid_env.kernels.crowded_sampler`), the
    same draws as the Python reading kept in the tests' oracle.
    """
    sampling = sampling or crowded_sampling()
    _check_crowded(sampling)
    q0, goal, centers, velocities, radii, rejected = sample_crowded_arrays(bit_generator_addresses([rng]), arm,
                                                                           sampling)
    return Instance(q0[0], goal[0], centers[0], velocities[0], radii[0], name="crowded"), int(rejected[0])


@dataclass(frozen=True)
class CrowdedScenario(SampledScenario):
    """``crowded``: :func:`sample_crowded_instance` with the env's obstacles; compiled, so the vector env draws
    its resets and autoresets in batches (:meth:`sample_rows`)."""

    compiled: ClassVar[bool] = True

    def sample(self, rng: np.random.Generator, settings: ScenarioSettings, pins: Pins) -> tuple[Instance, int]:
        return sample_crowded_instance(rng, settings.arm, _env_sampling(settings))

    def sample_rows(self, addresses: np.ndarray, settings: ScenarioSettings) -> tuple[np.ndarray, ...]:
        sampling = _env_sampling(settings)
        _check_crowded(sampling)
        return sample_crowded_arrays(addresses, settings.arm, sampling)


def _env_sampling(settings: ScenarioSettings) -> TrapSampling:
    return crowded_sampling(settings.n_obstacles, settings.obstacle_radius, settings.obstacle_speed_range)


CROWDED = CrowdedScenario("crowded", "level 2: every obstacle in the way, all moving",
                          min_obstacles=CROWDED_MIN_OBSTACLES, moving=True)
