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

Draws come from the generator's ``next_double`` in a fixed order (compiled, :func:`sample_drift_rows`), so an
episode depends only on the seed. The filter is ``strict``'s: goal reachable with a margin, goal and base clear,
every link clear at the start by ``start_clearance``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import validation
from ._jit import njit
from .arm import FloatArray, PlanarArm
from .kernels import uniform
from .scenarios import Instance, bit_generator_addresses

__all__ = ["DRIFT_SPEED_RANGE", "DriftSampling", "sample_drift_arrays", "sample_drift_instance", "sample_drift_rows"]

_jit = njit(cache=True, error_model="numpy")

#: The obstacle speeds of level 3, per step.
DRIFT_SPEED_RANGE = (0.01, 0.03)

# The settings as floats (:func:`drift_params`).
(D_GOAL_DISTANCE_LOW, D_GOAL_DISTANCE_HIGH, D_TRAP_RADIUS_LOW, D_TRAP_RADIUS_HIGH, D_RADIUS, D_LATERAL_OFFSET,
 D_DRIFT_OFFSET, D_SPEED_LOW, D_SPEED_HIGH, D_TRAP_SPEED_LOW, D_TRAP_SPEED_HIGH, D_HEADING_SPREAD, D_GOAL_MARGIN,
 D_START_CLEARANCE, D_GOAL_CLEARANCE, D_BASE_CLEARANCE, D_REACH, D_INNER_REACH, D_MAX_ATTEMPTS) = range(19)
N_DRIFT_PARAMS = 19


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


@_jit
def _place(function, state, positions, goal, lateral, n):  # pragma: no cover - compiled
    """A point off one of the trap rules' route lines (the rule, the fraction along the line and the signed offset
    off it, up to ``lateral``, drawn here): ``(x, y, nx, ny, offset)`` with the line's unit normal ``(nx, ny)``."""
    rule = min(int(uniform(function, state, 0.0, 3.0)), 2)
    fraction = uniform(function, state, 0.35, 0.75) if rule == 0 else uniform(function, state, 0.3, 0.7)
    offset = uniform(function, state, -lateral, lateral)
    gx, gy = goal[0], goal[1]
    if rule == 0:  # base_goal: from the base to the goal
        sx, sy, ex, ey = 0.0, 0.0, gx, gy
    elif rule == 1:  # ee_path: from the end-effector to the goal
        sx, sy, ex, ey = positions[n, 0], positions[n, 1], gx, gy
    else:  # bend: from the middle joint to its foot on the base-goal line
        sx, sy = positions[n // 2, 0], positions[n // 2, 1]
        norm = math.hypot(gx, gy)
        ax, ay = gx / norm, gy / norm
        along = sx * ax + sy * ay
        ex, ey = ax * along, ay * along
    lx, ly = ex - sx, ey - sy
    length = math.hypot(lx, ly)
    nx, ny = (-ly / length, lx / length) if length > 1e-9 else (0.0, 0.0)
    return sx + fraction * lx + offset * nx, sy + fraction * ly + offset * ny, nx, ny, offset


@_jit
def _feasible(lengths, s, q0, goal, centers, radii):  # pragma: no cover - compiled
    """``scenarios.is_feasible``'s tests on one candidate: goal within reach, goal and base clear, links clear."""
    gx, gy = goal[0], goal[1]
    goal_norm = math.hypot(gx, gy)
    if not s[D_INNER_REACH] + s[D_GOAL_MARGIN] <= goal_norm <= s[D_REACH] - s[D_GOAL_MARGIN]:
        return False
    for k in range(radii.shape[0]):
        if math.hypot(centers[k, 0] - gx, centers[k, 1] - gy) - radii[k] < s[D_GOAL_CLEARANCE]:
            return False
        if math.hypot(centers[k, 0], centers[k, 1]) - radii[k] < s[D_BASE_CLEARANCE]:
            return False
    x, y, angle = 0.0, 0.0, np.pi / 2
    for j in range(lengths.shape[0]):
        angle += q0[j]
        dx, dy = lengths[j] * math.cos(angle), lengths[j] * math.sin(angle)
        for k in range(radii.shape[0]):
            cx, cy = centers[k, 0], centers[k, 1]
            t = min(max(((cx - x) * dx + (cy - y) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
            if math.hypot(cx - x - t * dx, cy - y - t * dy) - radii[k] < s[D_START_CLEARANCE]:
                return False
        x, y = x + dx, y + dy
    return True


@_jit
def sample_drift_rows(bit_generators, lengths, s, q0, goal, centers, velocities, radii,
                      rejected):  # pragma: no cover - compiled
    """The ``drift`` protocol's rejection sampler, one instance per row ``e`` drawn from generator ``e``
    (``bit_generators (R, 2)``, :func:`~.scenarios.bit_generator_addresses`) into ``q0 (R, n)``, ``goal (R, 2)``,
    ``centers/velocities (R, K, 2)``, ``radii (R, K)``; the rejected draws into ``rejected (R,)``. Returns the
    first row that found none in ``s[D_MAX_ATTEMPTS]`` draws, or -1.

    Per candidate: ``n`` joints in ``[-π, π)``, the goal's angle and distance, then per obstacle its rule,
    position, speed and heading (the trap: radius and a random heading; a drifter: across its line, away from
    the side it starts on)."""
    n = lengths.shape[0]
    k_obs = radii.shape[1]
    positions = np.zeros((n + 1, 2))
    for e in range(bit_generators.shape[0]):
        function, state = bit_generators[e, 0], bit_generators[e, 1]
        attempts = 0
        found = False
        while not found and attempts < s[D_MAX_ATTEMPTS]:
            attempts += 1
            angle = np.pi / 2
            for j in range(n):
                q0[e, j] = uniform(function, state, -np.pi, np.pi)
                angle += q0[e, j]
                positions[j + 1, 0] = positions[j, 0] + lengths[j] * math.cos(angle)
                positions[j + 1, 1] = positions[j, 1] + lengths[j] * math.sin(angle)
            goal_angle = uniform(function, state, -np.pi, np.pi)
            distance = uniform(function, state, s[D_GOAL_DISTANCE_LOW], s[D_GOAL_DISTANCE_HIGH])
            goal[e, 0], goal[e, 1] = distance * math.cos(goal_angle), distance * math.sin(goal_angle)
            for k in range(k_obs):
                lateral = s[D_LATERAL_OFFSET] if k == 0 else s[D_DRIFT_OFFSET]
                x, y, nx, ny, offset = _place(function, state, positions, goal[e], lateral, n)
                centers[e, k, 0], centers[e, k, 1] = x, y
                if k == 0:
                    radii[e, k] = uniform(function, state, s[D_TRAP_RADIUS_LOW], s[D_TRAP_RADIUS_HIGH])
                    speed = uniform(function, state, s[D_TRAP_SPEED_LOW], s[D_TRAP_SPEED_HIGH])
                    heading = uniform(function, state, -np.pi, np.pi)
                else:
                    radii[e, k] = s[D_RADIUS]
                    speed = uniform(function, state, s[D_SPEED_LOW], s[D_SPEED_HIGH])
                    side = -1.0 if offset > 0.0 else 1.0  # towards the line and across it
                    heading = (math.atan2(side * ny, side * nx)
                               + uniform(function, state, -s[D_HEADING_SPREAD], s[D_HEADING_SPREAD]))
                velocities[e, k, 0], velocities[e, k, 1] = speed * math.cos(heading), speed * math.sin(heading)
            found = _feasible(lengths, s, q0[e], goal[e], centers[e], radii[e])
        rejected[e] = attempts - 1
        if not found:
            return e
    return -1


def sample_drift_arrays(bit_generators: NDArray[np.uint64], arm: PlanarArm, sampling: DriftSampling
                        ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """One ``drift`` instance per row of ``bit_generators``: ``q0 (R, n)``, ``goal (R, 2)``, ``centers (R, K, 2)``,
    ``velocities (R, K, 2)``, ``radii (R, K)`` and the rejected draws ``(R,)``."""
    r, n, k = bit_generators.shape[0], arm.n_joints, sampling.n_obstacles
    q0, goal, centers, velocities = np.empty((r, n)), np.empty((r, 2)), np.empty((r, k, 2)), np.empty((r, k, 2))
    radii, rejected = np.empty((r, k)), np.empty(r, dtype=np.int64)
    failed = sample_drift_rows(bit_generators, np.ascontiguousarray(arm.link_lengths, dtype=np.float64),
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


#: The level's settings apart from the env arguments (tuning replaces it).
LEVEL3_SAMPLING = DriftSampling()


def drift_sampling(n_obstacles: int, radius: float, speed_range: tuple[float, float]) -> DriftSampling:
    """The env's ``drift`` sampling: :data:`LEVEL3_SAMPLING` with the env's obstacle count, drifter radius and
    speeds (the trap's too)."""
    import dataclasses

    return dataclasses.replace(LEVEL3_SAMPLING, n_obstacles=n_obstacles, radius=radius, speed_range=speed_range)
