"""The ``strict`` random protocol (the env's default scenario, ``random``).

The same distributions as Table 1, continuous, only feasible instances kept (:func:`is_feasible`), optionally
moving obstacles (at ``obstacle_speed_range``); the rejected share is counted. The draws are compiled
(:func:`redundant_avoid_env.kernels.sample_strict_rows`), one candidate at a time from the episode's generator.
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .. import kernels, validation
from ..arm import BASE_ANGLE, FloatArray, PlanarArm, clearances_batch, joint_positions_batch
from .base import Instance, Pins, SampledScenario, ScenarioSettings

RANDOM_FRAMES = 200
#: The random (``strict``) protocol's coordinate square ``[-c, c]²`` of goals and obstacle centres.
COORDINATE_RANGE = 10.0


@dataclass(frozen=True)
class StrictSampling:
    """Settings of the ``strict`` random protocol (lengths in world units, speeds per step).

    | field | meaning | default |
    |---|---|---|
    | ``n_obstacles`` | obstacles per episode | 1 |
    | ``radius`` | obstacle radius | 0.5 |
    | ``speed_range`` | obstacle speed ``[lo, hi]`` per step; ``(0, 0)``: static | (0.0, 0.0) |
    | ``goal_margin`` | goal at least this far inside the reach | 0.5 |
    | ``start_clearance`` | every link this far from every obstacle at the start | 0.3 |
    | ``goal_clearance`` | goal this far from every obstacle surface | 0.5 |
    | ``base_clearance`` | base this far from every obstacle surface | 0.5 |
    | ``coordinate_range`` | goal and obstacle coordinates uniform in ``[-c, c]`` | 10.0 |
    """

    n_obstacles: int = 1
    radius: float = 0.5
    speed_range: tuple[float, float] = (0.0, 0.0)
    goal_margin: float = 0.5
    start_clearance: float = 0.3
    goal_clearance: float = 0.5
    base_clearance: float = 0.5
    coordinate_range: float = 10.0
    max_attempts: int = field(default=10_000, repr=False)

    def __post_init__(self) -> None:
        validation.integer_in_range("n_obstacles", self.n_obstacles, 0, 16)
        validation.ordered_pair("speed_range", self.speed_range, 0.0, 1.0)
        for name in ("radius", "coordinate_range"):
            validation.number_in_range(name, getattr(self, name), 0.0)
        for name in ("goal_margin", "start_clearance", "goal_clearance", "base_clearance"):
            validation.number_in_range(name, getattr(self, name), 0.0, low_inclusive=True)



def is_feasible(arm: PlanarArm, instance: Instance, sampling: StrictSampling) -> NDArray[np.bool_]:
    """Which of a batch of instances the ``strict`` protocol keeps: goal reachable with margin, start
    collision-free with margin, goal and base clear of every obstacle."""
    goal_norm = np.linalg.norm(instance.goal, axis=-1)
    reachable = (goal_norm <= arm.reach - sampling.goal_margin) & (goal_norm >= arm.inner_reach + sampling.goal_margin)
    positions = joint_positions_batch(instance.q0, arm.link_lengths)
    start_clear = np.all(clearances_batch(positions, instance.centers, instance.radii) >= sampling.start_clearance,
                         axis=(1, 2))
    goal_gap = np.linalg.norm(instance.centers - instance.goal[:, None, :], axis=-1) - instance.radii
    base_gap = np.linalg.norm(instance.centers, axis=-1) - instance.radii
    goal_clear = np.all(goal_gap >= sampling.goal_clearance, axis=1)
    base_clear = np.all(base_gap >= sampling.base_clearance, axis=1)
    return reachable & start_clear & goal_clear & base_clear


def _is_feasible_one(arm: PlanarArm, candidate: Instance, sampling: StrictSampling) -> bool:
    """:func:`is_feasible` for a batch of one, in plain Python floats: resets sample one candidate at a time, where
    a dozen numpy calls on 2-element arrays cost ~10x more than the arithmetic. Same tests, same order."""
    gx, gy = float(candidate.goal[0, 0]), float(candidate.goal[0, 1])
    goal_norm = math.hypot(gx, gy)
    if not (arm.inner_reach + sampling.goal_margin <= goal_norm <= arm.reach - sampling.goal_margin):
        return False
    centers = candidate.centers[0].tolist()
    radii = candidate.radii[0].tolist()
    for (cx, cy), r in zip(centers, radii, strict=True):
        if math.hypot(cx - gx, cy - gy) - r < sampling.goal_clearance:
            return False
        if math.hypot(cx, cy) - r < sampling.base_clearance:
            return False
    # Start clearance: every link segment against every obstacle (exact point-segment distance).
    x, y, angle = 0.0, 0.0, BASE_ANGLE
    for q, length in zip(candidate.q0[0].tolist(), arm.link_lengths.tolist(), strict=True):
        angle += q
        dx, dy = length * math.cos(angle), length * math.sin(angle)
        for (cx, cy), r in zip(centers, radii, strict=True):
            t = min(max(((cx - x) * dx + (cy - y) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
            if math.hypot(cx - x - t * dx, cy - y - t * dy) - r < sampling.start_clearance:
                return False
        x, y = x + dx, y + dy
    return True


def bit_generator_addresses(generators: Sequence[np.random.Generator]) -> NDArray[np.uint64]:
    """``(R, 3)`` the ``next_double`` function, state and ``next_uint32`` function addresses of each generator's
    bit generator (its ``ctypes`` interface), for the compiled samplers (:func:`~.kernels.sample_strict_rows` reads
    the first two, :func:`~.kernels.crowded_sampler.sample_crowded_rows` all three). Valid while the generators
    live: keep them."""
    out = np.empty((len(generators), 3), dtype=np.uint64)
    for e, generator in enumerate(generators):
        interface = generator.bit_generator.ctypes
        out[e, 0] = ctypes.cast(interface.next_double, ctypes.c_void_p).value
        out[e, 1] = interface.state_address
        out[e, 2] = ctypes.cast(interface.next_uint32, ctypes.c_void_p).value
    return out


@functools.lru_cache(maxsize=64)
def _strict_params(reach: float, inner_reach: float, sampling: StrictSampling) -> FloatArray:
    s = np.zeros(kernels.N_SAMPLING_PARAMS)
    s[kernels.S_RADIUS] = sampling.radius
    s[kernels.S_SPEED_LOW], s[kernels.S_SPEED_HIGH] = sampling.speed_range
    s[kernels.S_GOAL_MARGIN] = sampling.goal_margin
    s[kernels.S_START_CLEARANCE] = sampling.start_clearance
    s[kernels.S_GOAL_CLEARANCE] = sampling.goal_clearance
    s[kernels.S_BASE_CLEARANCE] = sampling.base_clearance
    s[kernels.S_COORDINATE_RANGE] = sampling.coordinate_range
    s[kernels.S_REACH] = reach
    s[kernels.S_INNER_REACH] = inner_reach
    s[kernels.S_MAX_ATTEMPTS] = sampling.max_attempts
    s.setflags(write=False)
    return s


def strict_params(arm: PlanarArm, sampling: StrictSampling) -> FloatArray:
    """The kernels' ``(N_SAMPLING_PARAMS,)`` read-only array of ``sampling`` on ``arm`` (cached)."""
    return _strict_params(arm.reach, arm.inner_reach, sampling)


def sample_strict_arrays(
    bit_generators: NDArray[np.uint64], arm: PlanarArm, sampling: StrictSampling
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """One feasible ``strict`` instance per row of ``bit_generators`` (:func:`bit_generator_addresses`), each
    drawn from its own generator as :func:`sample_strict_instance` draws it: ``q0 (R, n)``, ``goal (R, 2)``,
    ``centers (R, K, 2)``, ``velocities (R, K, 2)``, ``radii (R, K)`` and the rejected draws ``(R,)``."""
    r, n, k = bit_generators.shape[0], arm.n_joints, sampling.n_obstacles
    q0, goal, centers, velocities = np.empty((r, n)), np.empty((r, 2)), np.empty((r, k, 2)), np.empty((r, k, 2))
    radii, rejected = np.empty((r, k)), np.empty(r, dtype=np.int64)
    failed = kernels.sample_strict_rows(bit_generators, np.ascontiguousarray(arm.link_lengths, dtype=np.float64),
                                        strict_params(arm, sampling), q0, goal, centers, velocities, radii, rejected)
    if failed >= 0:
        raise RuntimeError(
            f"no feasible instance in {sampling.max_attempts} draws: loosen the StrictSampling margins or reduce "
            f"n_obstacles/radius ({sampling!r})"
        )
    return q0, goal, centers, velocities, radii, rejected


def sample_strict_instance(
    rng: np.random.Generator, arm: PlanarArm, sampling: StrictSampling
) -> tuple[Instance, int]:
    """One feasible ``strict`` instance (unbatched) and how many infeasible draws were rejected before it.

    Draws one candidate at a time from ``rng`` so that the sequence of instances depends only on the seed: per
    candidate ``rng.uniform(-π, π, n)`` joints, ``rng.uniform(-c, c, 2)`` goal, ``rng.uniform(-c, c, (K, 2))``
    centres, ``rng.uniform(*speed_range, K)`` speeds, ``rng.uniform(-π, π, K)`` headings, kept if
    :func:`is_feasible` (compiled: :func:`~.kernels.sample_strict_rows`, the same numbers).
    """
    q0, goal, centers, velocities, radii, rejected = sample_strict_arrays(bit_generator_addresses([rng]), arm,
                                                                          sampling)
    return Instance(q0[0], goal[0], centers[0], velocities[0], radii[0], name="random"), int(rejected[0])



@dataclass(frozen=True)
class StrictScenario(SampledScenario):
    """``random``: a feasible ``strict`` instance of the env's ``n_obstacles`` (0 allowed) at its speeds."""

    compiled: ClassVar[bool] = True

    def _goal_problem(self, arm: PlanarArm) -> str | None:
        share = validation.goal_share(float(arm.reach), float(arm.inner_reach), 0.5, COORDINATE_RANGE)
        if share < validation.MIN_GOAL_SHARE:
            c = COORDINATE_RANGE
            return (f"the random scenario draws goals in [-{c:g}, {c:g}]² and keeps those within reach - 0.5; "
                    f"with link_lengths of reach {arm.reach:g} only {100 * share:.2f} % of draws could be kept "
                    f"(need >= {100 * validation.MIN_GOAL_SHARE:g} %): lengthen the links or use "
                    f"scenario='random_report' with pinned reset options")
        return None

    def check(self, settings: ScenarioSettings) -> None:
        arm = settings.arm
        problem = self._goal_problem(arm)
        if problem is not None:
            raise ValueError(f"scenario={self.name!r} with link_lengths={arm.link_lengths.tolist()}: {problem}")
        c, radius, half_width = COORDINATE_RANGE, settings.obstacle_radius, settings.workspace_half_width
        if settings.obstacle_speed_range[1] > 0 and half_width < c + radius:
            raise ValueError(
                f"workspace_half_width must be >= {c:g} + obstacle_radius = {c + radius:g} for the random "
                f"scenario's moving obstacles (centres drawn in [-{c:g}, {c:g}]² must start inside the box they "
                f"bounce in), got {half_width:g}"
            )

    def check_reset(self, settings: ScenarioSettings, pins: Pins, start_pinned: bool) -> None:
        problem = self._goal_problem(settings.arm)
        if problem is not None:
            raise ValueError(f"options['scenario']={self.name!r}: {problem}")

    def sample(self, rng: np.random.Generator, settings: ScenarioSettings, pins: Pins) -> tuple[Instance, int]:
        if {"q0", "goal", "centers"} <= set(pins):  # all pinned: nothing to sample
            return Instance(**pins, name=self.name), 0
        return sample_strict_instance(rng, settings.arm, settings.sampling)

    def sample_rows(self, addresses: np.ndarray, settings: ScenarioSettings) -> tuple[np.ndarray, ...]:
        return sample_strict_arrays(addresses, settings.arm, settings.sampling)


RANDOM = StrictScenario("random", "feasible strict instances of n_obstacles obstacles at obstacle_speed_range",
                        min_obstacles=0, moving=True)
