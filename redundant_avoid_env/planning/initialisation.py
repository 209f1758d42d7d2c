"""The optimiser's initialisations: straight lines in joint space to damped-least-squares IK solutions of different
bending families (and the start held still, and an optional warm start), each over the horizon it needs, tried
in order of their initial cost."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..arm import BASE_ANGLE
from ..task import wrap_angle
from . import factors
from .problem import _Problem
from .settings import IK_TRACK_STRIDE, PlannerConfig

FloatArray = NDArray[np.float64]


class Candidate(NamedTuple):
    """One initialisation: its name, its end configuration (or, for ``warm_start``, its support states) and the
    number of intervals it is first optimised over."""

    name: str
    value: FloatArray
    horizon: int


def _ik_seeds(q0: FloatArray, goal: FloatArray, rng: np.random.Generator, count: int) -> list[tuple[str, FloatArray]]:
    """Seeds of the IK initialisations, in order: the start, its mirror image across the base–goal line, uniform
    bends either way pointing at the goal, then random configurations."""
    n = q0.shape[0]
    phi = math.atan2(goal[1], goal[0])
    mirror = -q0.copy()
    mirror[0] = 2 * phi - np.pi - q0[0]  # first link angle θ -> 2φ - θ, every later relative angle negated
    seeds: list[tuple[str, FloatArray]] = [("start", q0.copy()), ("mirror", mirror)]
    for sign in (1.0, -1.0):
        bend = np.full(n, sign * 0.5)
        bend[0] = phi - BASE_ANGLE - sign * 0.5 * (n - 1) / 2
        seeds.append((f"bend{'+' if sign > 0 else '-'}", bend))
    seeds.append(("negated", -q0.copy()))
    while len(seeds) < count:
        seeds.append((f"random{len(seeds)}", rng.uniform(-np.pi, np.pi, n)))
    return seeds[:count]


def candidates(q0: FloatArray, goal: FloatArray, track: FloatArray, radii: FloatArray, lengths: FloatArray,
               moving: bool, config: PlannerConfig, warm_start: FloatArray | None) -> list[Candidate]:
    """The initialisations, in order: the warm start (if it has the full horizon's shape and is finite), straight
    lines to the IK solutions of :func:`_ik_seeds` (the shortest way round each joint), each over the horizon it
    needs (``horizon_slack`` times the time at the speed limit, or the full one), and the start held still."""
    full = config.n_intervals
    rng = np.random.default_rng(config.seed)
    # The goal configuration is pushed clear of every obstacle position over the horizon (the arrival time is
    # not known yet; a moving obstacle must not sweep the arm at the goal).
    goal_centers = np.ascontiguousarray(track[::IK_TRACK_STRIDE].reshape(-1, 2)) if moving else np.ascontiguousarray(
        track[-1])
    goal_radii = np.tile(radii, track[::IK_TRACK_STRIDE].shape[0]) if moving else radii
    vmax_interval = config.speed_fraction * config.max_joint_speed * config.steps_per_state
    found: list[Candidate] = []
    if warm_start is not None:
        warm = np.asarray(warm_start, dtype=np.float64)
        if warm.shape == (full + 1, lengths.shape[0]) and np.all(np.isfinite(warm)):
            warm = warm.copy()
            warm[0] = q0
            found.append(Candidate("warm_start", warm, full))
    for name, seed in _ik_seeds(q0, goal, rng, config.n_initialisations):
        # factors._ik looked up at call time: the planner benchmark swaps it for its plain-Python original.
        q_goal = factors._ik(seed, goal, lengths, goal_centers, goal_radii, config.safety_margin, 200, 0.05)
        q_goal = q0 + wrap_angle(q_goal - q0)
        needed = math.ceil(config.horizon_slack * float(np.max(np.abs(q_goal - q0))) / vmax_interval)
        horizon = int(np.clip(needed, config.min_intervals, full)) if config.adaptive_horizon else full
        found.append(Candidate(name, q_goal, horizon))
    found.append(Candidate("hold", q0.copy(), full))
    return found


def initial_states(candidate: Candidate, q0: FloatArray, horizon: int) -> FloatArray:
    """The support states ``(horizon + 1, n)`` a candidate starts the optimiser from."""
    if candidate.name == "warm_start":
        return candidate.value
    w = np.linspace(0.0, 1.0, horizon + 1)[:, None]
    return q0 + w * (candidate.value - q0)


def trial_order(found: list[Candidate], problem: _Problem, q0: FloatArray, n_initialisations: int) -> list[int]:
    """Indices of the candidates to optimise, most promising first (the full-horizon graph's error at each
    initialisation), the warm start always first; at most ``n_initialisations`` besides the warm start."""
    full = problem.config.n_intervals
    initial = [(problem.graph.error(problem.values(initial_states(c, q0, full))), i) for i, c in enumerate(found)]
    order = [i for _, i in sorted(initial)]
    warm_first = bool(found) and found[0].name == "warm_start"
    if warm_first:
        order = [0] + [i for i in order if i != 0]
    return order[: n_initialisations + (1 if warm_first else 0)]
