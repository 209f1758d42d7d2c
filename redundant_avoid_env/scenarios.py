"""Episode instances: the report's named scenarios and the random protocols.

An :class:`Instance` fixes everything an episode starts from: initial joints, goal and obstacles (centre,
velocity per step, radius). Named scenarios (:data:`NAMED_SCENARIOS`: ``free``, ``arm_blocked``, ``on_path``,
``moving``, ``moving_crossing``, ``failure``) reproduce the values of the report's notebook: six links of 2.0,
``q0 = (60, 0, 0, −30, 0, −30)°``, goal (2.5, −7.5), obstacle diameter 1.0, 100 frames. Random ones are drawn from
a :class:`numpy.random.Generator` (in the env: Gymnasium's ``np_random``):

* ``report`` — Table 1 as the report ran it (integer-degree joints, ``randint(−100, 100)/10`` goal and centre, a
  static obstacle), every instance kept;
* ``strict`` — the same distributions, continuous, only feasible instances kept (:func:`is_feasible`), optionally
  moving obstacles; the rejected share is counted;
* ``trap`` — obstacles *in the way* (difficulty level 1, :func:`sample_trap_instance`, :class:`TrapSampling`);
* ``crowded`` — every obstacle in the way, all moving (level 2, :func:`sample_crowded_instance`).
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import kernels, validation
from .arm import BASE_ANGLE, FloatArray, PlanarArm, clearances_batch, joint_positions_batch

REPORT_Q0_DEGREES = (60.0, 0.0, 0.0, -30.0, 0.0, -30.0)
REPORT_GOAL = (2.5, -7.5)
REPORT_OBSTACLE_RADIUS = 0.5
REPORT_FRAMES = 100
RANDOM_FRAMES = 200


@dataclass(frozen=True)
class Instance:
    """Initial conditions of one episode. Arrays: ``q0 (n,)``, ``goal (2,)``, ``centers/velocities (K, 2)``,
    ``radii (K,)``."""

    q0: FloatArray
    goal: FloatArray
    centers: FloatArray
    velocities: FloatArray
    radii: FloatArray
    name: str = "custom"

    @property
    def n_obstacles(self) -> int:
        return int(self.radii.shape[0])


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


def _report_instance(name: str, goal: tuple[float, float], center: tuple[float, float],
                     velocity: tuple[float, float] = (0.0, 0.0)) -> Instance:
    return Instance(
        q0=np.deg2rad(np.array(REPORT_Q0_DEGREES)),
        goal=np.array(goal, dtype=np.float64),
        centers=np.array([center], dtype=np.float64),
        velocities=np.array([velocity], dtype=np.float64),
        radii=np.array([REPORT_OBSTACLE_RADIUS]),
        name=name,
    )


NAMED_SCENARIOS: dict[str, Instance] = {
    "free": _report_instance("free", REPORT_GOAL, (20.0, 20.0)),
    "arm_blocked": _report_instance("arm_blocked", REPORT_GOAL, (0.0, -2.5)),
    "on_path": _report_instance("on_path", REPORT_GOAL, (2.0, -5.0)),
    "moving": _report_instance("moving", REPORT_GOAL, (-2.5, -5.0), (-0.06, 0.12)),
    "moving_crossing": _report_instance("moving_crossing", REPORT_GOAL, (7.5, -2.5), (-0.12, -0.12)),
    "failure": _report_instance("failure", (7.5, 5.0), (0.0, 2.5)),
}
SCENARIO_NAMES = (*NAMED_SCENARIOS, "random")
#: What the env accepts: also ``random_report``, the Table-1 distribution without the feasibility filter.
ENV_SCENARIO_NAMES = (*SCENARIO_NAMES, "random_report", "trap", "trap_moving", "crowded", "drift")


def named_scenario(name: str) -> Instance:
    """One of the report's scenarios by name (see the module table)."""
    try:
        return NAMED_SCENARIOS[name]
    except KeyError:
        raise ValueError(f"scenario must be one of {SCENARIO_NAMES}, got {name!r}") from None


# ----------------------------------------------------------------------------------------------------------
# Random protocols
# ----------------------------------------------------------------------------------------------------------

#: Table 1's collision test: a joint or link midpoint within this distance of the obstacle centre.
REPORT_COLLISION_DISTANCE = 1.0
#: Table 1's avoidance trigger: a checked point within this distance of the centre (1.2 × diameter).
REPORT_TRIGGER_DISTANCE = 1.2


def sample_report_instances(rng: np.random.Generator, n_episodes: int, n_joints: int = 6, *,
                            angle_entries: int | None = None, inclusive_randint: bool = False) -> Instance:
    """``n_episodes`` Table-1 instances, batched (``q0 (E, n)``, ``goal (E, 2)``, ``centers (E, 1, 2)`` …).

    The obstacle is given radius :data:`REPORT_COLLISION_DISTANCE`, so that a (segment) clearance below 0 is the
    report's collision and its trigger is a clearance of ``1.2 - 1.0``. Readings of the report's notebook (for
    ``scripts/report_fidelity.py``): ``angle_entries`` angles drawn per instance, of which the first ``n_joints``
    are used (the notebook's fictitious 7th entry); ``inclusive_randint``: coordinates ``randint(-100, 100)`` with
    100 included (Python's ``random.randint``), instead of numpy's exclusive upper bound.
    """
    entries = n_joints if angle_entries is None else int(angle_entries)
    if entries < n_joints:
        raise ValueError(f"angle_entries must be >= n_joints ({n_joints}), got {angle_entries!r}")
    high = 101 if inclusive_randint else 100
    q0 = np.deg2rad(rng.integers(-180, 180, size=(n_episodes, entries)).astype(np.float64))[:, :n_joints].copy()
    goal = rng.integers(-100, high, size=(n_episodes, 2)) / 10.0
    centers = (rng.integers(-100, high, size=(n_episodes, 1, 2)) / 10.0).astype(np.float64)
    return Instance(q0, goal, centers, np.zeros_like(centers), np.full((n_episodes, 1), REPORT_COLLISION_DISTANCE),
                    name="random-report")


def sample_report_instance(rng: np.random.Generator, n_joints: int = 6) -> Instance:
    """One Table-1 instance (unbatched), for the env's ``random_report`` scenario: the report's distribution,
    kept whatever it is (goal possibly out of reach, start possibly in collision, obstacle possibly on the base)."""
    q0 = np.deg2rad(rng.integers(-180, 180, size=n_joints).astype(np.float64))
    goal = rng.integers(-100, 100, size=2) / 10.0
    center = rng.integers(-100, 100, size=(1, 2)) / 10.0
    return Instance(q0, goal, center, np.zeros((1, 2)), np.array([REPORT_COLLISION_DISTANCE]), name="random_report")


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
    """``(R, 2)`` the ``next_double`` function and state addresses of each generator's bit generator (its
    ``ctypes`` interface), for :func:`~.kernels.sample_strict_rows`. Valid while the generators live: keep them."""
    out = np.empty((len(generators), 2), dtype=np.uint64)
    for e, generator in enumerate(generators):
        interface = generator.bit_generator.ctypes
        out[e, 0] = ctypes.cast(interface.next_double, ctypes.c_void_p).value
        out[e, 1] = interface.state_address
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


# ----------------------------------------------------------------------------------------------------------
# Trap protocol: obstacles in the way
# ----------------------------------------------------------------------------------------------------------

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


# ----------------------------------------------------------------------------------------------------------
# Crowded protocol (difficulty level 2): several moving obstacles, every one of them placed in the way
# ----------------------------------------------------------------------------------------------------------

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
