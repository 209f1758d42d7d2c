"""The planner: :func:`plan_trajectory` runs Levenberg–Marquardt from each initialisation in turn (with early
stopping on the exact certificate) and keeps the best :class:`Plan`; :func:`plan_instance` and :func:`certify` (the
offline feasibility oracle) are its front ends for episode instances."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..obstacles import keepout_radii
from ..scenarios import Instance
from .checks import _check_inputs, _interpolate, predict_centers
from .initialisation import Candidate, candidates, initial_states, trial_order
from .problem import _Problem
from .settings import CERTIFY_CONFIG, EARLY_STOP_EVERY, PlannerConfig

__all__ = ["Plan", "plan_trajectory", "plan_instance", "certify"]

FloatArray = NDArray[np.float64]

#: ``(collision_free, goal_reached, speed_ok, goal_error, min_clearance)``: :meth:`_Problem.certificate`.
Certificate = tuple[bool, bool, bool, float, float]
#: The best solution so far: ``(rank, states, certificate, cost, initialisation name)``.
Best = tuple[tuple[int, float], FloatArray, Certificate, float, str]


@dataclass(frozen=True)
class Plan:
    """A planned trajectory and its certificate.

    Attributes:
        states: support states ``(T + 1, n)``.
        steps: the trajectory at every env step ``(T · steps_per_state + 1, n)`` (linear between supports).
        feasible: ``collision_free and goal_reached and speed_ok``.
        collision_free: no link touches an obstacle at ``check_resolution`` points per env step.
        goal_reached: the last state's end-effector is within ``goal_tolerance`` of the goal.
        speed_ok: no joint moves more than ``max_joint_speed`` in one env step.
        goal_error: end-effector distance to the goal at the end.
        min_clearance: smallest link clearance over the fine check (``inf`` without obstacles).
        cost: the factor graph's error at the solution.
        iterations: Levenberg–Marquardt iterations, summed over the initialisations tried.
        solve_time: wall seconds of the whole call.
        initialisation: name of the initialisation the plan came from.
        n_tried: initialisations optimised.
    """

    states: FloatArray
    steps: FloatArray
    feasible: bool
    collision_free: bool
    goal_reached: bool
    speed_ok: bool
    goal_error: float
    min_clearance: float
    cost: float
    iterations: int
    solve_time: float
    initialisation: str
    n_tried: int


class _Horizons:
    """The planning problem over each horizon (a prefix of the obstacle track), built on first use."""

    def __init__(self, q0: FloatArray, goal: FloatArray, track: FloatArray, radii: FloatArray, lengths: FloatArray,
                 config: PlannerConfig) -> None:
        self.q0, self.goal, self.track, self.radii, self.lengths, self.config = q0, goal, track, radii, lengths, config
        self._problems: dict[int, _Problem] = {}

    def __call__(self, n_intervals: int) -> _Problem:
        if n_intervals not in self._problems:
            self._problems[n_intervals] = _Problem(
                self.q0, self.goal, self.track[: n_intervals * self.config.steps_per_state + 1], self.radii,
                self.lengths, self.config.with_(n_intervals=n_intervals))
        return self._problems[n_intervals]


def _obstacle_track(centers: FloatArray, velocities: FloatArray, radii: FloatArray, keepout: ArrayLike | None,
                    config: PlannerConfig) -> tuple[FloatArray, bool]:
    """The obstacle centres ``(n_steps + 1, K, 2)`` at every env step of the longest horizon (predicted with the
    env's motion and bounces if any obstacle moves, else held) and whether any moves."""
    if keepout is None:
        keepout = keepout_radii(centers, radii, config.base_keepout) if radii.size else np.zeros(0)
    moving = bool(np.any(velocities != 0))
    track = predict_centers(centers, velocities, radii, config.n_steps, config.workspace_half_width,
                            np.asarray(keepout, np.float64)) if moving else np.repeat(centers[None],
                                                                                      config.n_steps + 1, axis=0)
    return track, moving


def _lm_params(config: PlannerConfig) -> gtsam.LevenbergMarquardtParams:
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(config.max_iterations)
    params.setRelativeErrorTol(1e-4)
    params.setAbsoluteErrorTol(1e-6)
    return params


def _search(found: list[Candidate], order: list[int], problem_for: Callable[[int], _Problem], q0: FloatArray,
            config: PlannerConfig) -> tuple[Best | None, int, int]:
    """Optimise the candidates in ``order`` within the iteration budget: ``(best, iterations, tried)``; ``best`` is
    ``None`` if every start failed numerically."""
    full = config.n_intervals
    params = _lm_params(config)
    best: Best | None = None
    iterations = 0
    tried = 0
    for index in order:
        if iterations >= config.max_total_iterations:
            break
        candidate = found[index]
        tried += 1
        horizons = [candidate.horizon] + ([full] if candidate.horizon < full else [])
        feasible = False
        for horizon in horizons:  # the short horizon first; the full one if it fails collision-free
            sub = problem_for(horizon)
            optimizer = gtsam.LevenbergMarquardtOptimizer(sub.graph, sub.values(initial_states(candidate, q0, horizon)),
                                                          params)
            solution, used = _optimize(optimizer, sub, sub.config)
            iterations += used
            if solution is None:
                continue
            cert = sub.certificate(solution)
            cost = float(sub.graph.error(sub.values(solution)))
            feasible = cert[0] and cert[1] and cert[2]
            # Rank: feasible first, then collision-free, then by cost.
            rank = (0 if feasible else (1 if cert[0] else 2), cost)
            if best is None or rank < best[0]:
                best = (rank, solution, cert, cost, candidate.name)
            if feasible or not cert[0]:  # more time helps a plan that is too fast, rarely one that collides
                break
        if feasible and config.stop_at_first_feasible:
            break
    return best, iterations, tried


def plan_trajectory(
    q0: ArrayLike,
    goal: ArrayLike,
    centers: ArrayLike,
    radii: ArrayLike,
    velocities: ArrayLike | None = None,
    config: PlannerConfig | None = None,
    link_lengths: Sequence[float] | ArrayLike = (2.0,) * 6,
    keepout: ArrayLike | None = None,
    warm_start: FloatArray | None = None,
) -> Plan:
    """Plan a trajectory from ``q0`` to an end-effector position ``goal`` among circular obstacles.

    Args:
        q0: start configuration ``(n,)``.
        goal: end-effector goal ``(2,)``.
        centers, radii, velocities: obstacles ``(K, 2)``, ``(K,)``, ``(K, 2)`` per env step (default static).
        config: planner settings (default :class:`PlannerConfig`).
        link_lengths: the arm's links.
        keepout: per-obstacle base keep-out radius ``(K,)`` (default the env's rule from ``config.base_keepout``).
        warm_start: support states ``(T + 1, n)`` tried first (e.g. the shifted previous plan).

    Returns:
        The best feasible :class:`Plan` found, or the least infeasible one (never raises on an unsolvable
        instance; an infeasible plan has ``feasible=False``).
    """
    start = time.perf_counter()
    config = config or PlannerConfig()
    lengths = np.asarray(link_lengths, dtype=np.float64)
    q0, goal, centers, velocities, radii = _check_inputs(q0, goal, centers, velocities, radii, lengths.shape[0])
    track, moving = _obstacle_track(centers, velocities, radii, keepout, config)
    problem_for = _Horizons(q0, goal, track, radii, lengths, config)
    problem = problem_for(config.n_intervals)
    found = candidates(q0, goal, track, radii, lengths, moving, config, warm_start)
    order = trial_order(found, problem, q0, config.n_initialisations)
    best, iterations, tried = _search(found, order, problem_for, q0, config)
    if best is None:  # every start failed numerically: report the straight line, certified
        solution = initial_states(found[order[0]], q0, config.n_intervals)
        best = ((3, math.inf), solution, problem.certificate(solution), math.inf, found[order[0]].name)
    _, solution, (collision_free, reached, speed_ok, error, clearance), cost, name = best
    return Plan(
        states=solution,
        steps=_interpolate(solution, config.steps_per_state),
        feasible=bool(collision_free and reached and speed_ok),
        collision_free=bool(collision_free),
        goal_reached=bool(reached),
        speed_ok=bool(speed_ok),
        goal_error=error,
        min_clearance=clearance,
        cost=cost,
        iterations=iterations,
        solve_time=time.perf_counter() - start,
        initialisation=name,
        n_tried=tried,
    )


def _optimize(optimizer: gtsam.LevenbergMarquardtOptimizer, problem: _Problem, config: PlannerConfig
              ) -> tuple[FloatArray | None, int]:
    """Levenberg–Marquardt iterations with early stopping: every ``EARLY_STOP_EVERY`` iterations the iterate is
    certified and returned as soon as it is feasible; otherwise until the relative error decrease is below
    1e-4 or ``max_iterations``. ``None`` if the linear system became indeterminate or non-finite."""
    previous = optimizer.error()
    used = 0
    try:
        for used in range(1, config.max_iterations + 1):
            optimizer.iterate()
            error = optimizer.error()
            if not math.isfinite(error):
                return None, used
            if used % EARLY_STOP_EVERY == 0:
                states = problem.states(optimizer.values())
                collision_free, reached, speed_ok, _, _ = problem.certificate(states)
                if collision_free and reached and speed_ok:
                    return states, used
            if previous - error <= 1e-4 * previous or error < 1e-9:
                break
            previous = error
    except RuntimeError:  # an indeterminate linear system: a failed start
        return None, used
    states = problem.states(optimizer.values())
    return (states if np.all(np.isfinite(states)) else None), used


def plan_instance(instance: Instance, config: PlannerConfig | None = None,
                  link_lengths: Sequence[float] | ArrayLike = (2.0,) * 6) -> Plan:
    """:func:`plan_trajectory` for an episode :class:`~redundant_avoid_env.scenarios.Instance` (unbatched)."""
    return plan_trajectory(instance.q0, instance.goal, instance.centers, instance.radii, instance.velocities,
                           config=config, link_lengths=link_lengths)


def certify(instances: Sequence[Instance], config: PlannerConfig | None = None,
            link_lengths: Sequence[float] | ArrayLike = (2.0,) * 6, **changes: Any) -> list[Plan]:
    """The feasibility oracle: plan every instance offline with a generous budget (:data:`CERTIFY_CONFIG`, or
    ``config``, with ``changes`` applied). ``plan.feasible`` certifies the instance solvable; an instance not
    certified may still be solvable (the oracle is sound, not complete)."""
    config = (config or CERTIFY_CONFIG).with_(**changes) if changes else (config or CERTIFY_CONFIG)
    return [plan_instance(instance, config, link_lengths) for instance in instances]
