"""Trajectory optimisation for the arm as a GTSAM factor graph, after GPMP2 (Mukadam et al., IJRR 2018).

The unknowns are the support states ``q_0 … q_T`` (joint vectors), ``steps_per_state`` env steps apart; the graph
holds a tight prior on ``q_0``, ``BetweenFactorVector`` smoothness, one interval ``CustomFactor`` per pair of
supports (joint-speed hinges ``(|Δq_j| − v)₊`` and obstacle hinges ``(ε − d_ik)₊`` of every link ``i`` to every
obstacle ``k`` at ``check_resolution`` points per env step, obstacles at their predicted positions, so no link
tunnels through an obstacle between supports) and a goal ``CustomFactor`` on ``fk(q_T)``; error and Jacobians are
numba-compiled. ``d_ik`` is the exact segment clearance, with gradient ``−n · ∂p/∂q`` at the closest point ``p``.
Obstacles are predicted with the env's own motion and bounces (:func:`predict_centers`). The README ("Planning
around obstacles") has the factor table and the results.

:func:`plan_trajectory` runs Levenberg–Marquardt from several initialisations (straight lines in joint space to
damped-least-squares IK solutions of different bending families, and the start held still) in order of their
initial cost, and keeps the best feasible :class:`Plan`: no collision at ``check_resolution`` points per env step,
the joint-speed limit at every env step, the end-effector within ``goal_tolerance`` of the goal.
:func:`certify` is the offline feasibility oracle (the same planner, a generous budget); :func:`check_trajectory`
the same exact check for any joint trajectory at env steps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import gtsam
import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import validation
from .arm import BASE_ANGLE, clearances_batch, joint_positions_batch
from .kernels import closest_fraction, damped_two_rows, joint_jacobian_column, joint_positions, link_point_gap
from .obstacles import advance_obstacles, keepout_radii
from .scenarios import Instance
from .task import wrap_angle

__all__ = ["PlannerConfig", "Plan", "plan_trajectory", "plan_instance", "certify", "predict_centers",
           "interval_error", "goal_error", "trajectory_clearance", "CERTIFY_CONFIG", "TrajectoryCheck",
           "check_trajectory"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of :func:`plan_trajectory` (lengths in world units, times in env steps).

    | field | meaning | default |
    |---|---|---|
    | ``n_intervals`` | ``T``: support states ``q_0 … q_T`` (the longest horizon) | 30 |
    | ``steps_per_state`` | env steps between two supports | 2 |
    | ``max_joint_speed`` | the env's limit, rad per step | 0.2 |
    | ``speed_fraction`` | the plan's hinge at this fraction of the limit (tracking headroom) | 0.9 |
    | ``safety_margin`` | obstacle hinge ``ε``: clearance the optimiser keeps | 0.3 |
    | ``goal_tolerance`` | a plan is feasible if it ends this close to the goal | 0.05 |
    | ``n_initialisations`` | initialisations tried at most | 8 |
    | ``max_iterations`` | Levenberg–Marquardt iterations per initialisation | 60 |
    | ``stop_at_first_feasible`` | early stopping: return the first feasible plan | ``True`` |
    | ``max_total_iterations`` | no new initialisation after this many iterations (deterministic budget) | 240 |
    | ``check_resolution`` | points per env step of the exact collision check | 4 |
    | ``seed`` | seed of the random IK initialisations | 0 |
    | ``adaptive_horizon`` | each initialisation over the intervals it needs (see below) | ``True`` |
    | ``min_intervals``, ``horizon_slack`` | the shortest adaptive horizon; its slack over the speed limit | 6, 3.0 |
    | ``workspace_half_width``, ``base_keepout`` | the env's bounce rules for moving obstacles | 15.0, 1.0 |

    With ``adaptive_horizon`` an initialisation spans ``horizon_slack`` times the intervals its largest joint
    motion needs at the speed limit (between ``min_intervals`` and ``n_intervals``); a plan that fails only by
    being too fast is re-optimised over the full ``n_intervals``.
    """

    n_intervals: int = 30
    steps_per_state: int = 2
    max_joint_speed: float = 0.2
    speed_fraction: float = 0.9
    safety_margin: float = 0.3
    goal_tolerance: float = 0.05
    n_initialisations: int = 8
    max_iterations: int = 60
    stop_at_first_feasible: bool = True
    check_resolution: int = 4
    seed: int = 0
    workspace_half_width: float = 15.0
    base_keepout: float = 1.0
    max_total_iterations: int = 240
    adaptive_horizon: bool = True
    min_intervals: int = 6
    horizon_slack: float = 3.0
    prior_sigma: float = 1e-4
    smooth_sigma: float = 1.0
    goal_sigma: float = 0.005
    hinge_sigma: float = 0.01

    def __post_init__(self) -> None:
        for name in ("n_intervals", "steps_per_state", "n_initialisations", "max_iterations", "check_resolution",
                     "min_intervals", "max_total_iterations"):
            validation.integer_in_range(name, getattr(self, name), 1)
        if self.min_intervals > self.n_intervals:
            raise ValueError(f"min_intervals must be <= n_intervals ({self.n_intervals}), got {self.min_intervals}")
        for name in ("max_joint_speed", "safety_margin", "goal_tolerance", "workspace_half_width", "prior_sigma",
                     "horizon_slack", "smooth_sigma", "goal_sigma", "hinge_sigma"):
            validation.number_in_range(name, getattr(self, name), 0.0)
        validation.number_in_range("speed_fraction", self.speed_fraction, 0.0, 1.0)
        validation.number_in_range("base_keepout", self.base_keepout, 0.0, low_inclusive=True)

    def with_(self, **changes: Any) -> PlannerConfig:
        return replace(self, **changes)

    @property
    def n_steps(self) -> int:
        """Env steps the plan spans."""
        return self.n_intervals * self.steps_per_state


#: The IK keeps the goal configuration clear of a moving obstacle's positions at every this many env steps.
IK_TRACK_STRIDE = 5

#: Early stopping: certify the iterate every this many Levenberg–Marquardt iterations.
EARLY_STOP_EVERY = 3

#: The feasibility oracle's generous budget: more initialisations and iterations, all of them tried.
CERTIFY_CONFIG = PlannerConfig(n_initialisations=24, max_iterations=150, stop_at_first_feasible=True,
                               n_intervals=40, max_total_iterations=1_000_000)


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


# ----------------------------------------------------------------------------------------------------------
# Compiled kinematics and factor errors
# ----------------------------------------------------------------------------------------------------------


# Kinematics, the jacobian, the pseudo-inverse and the link–obstacle gap are the kernels' (kernels.geometry).
@numba.njit(cache=True)
def _positions(q: FloatArray, lengths: FloatArray) -> FloatArray:
    out = np.empty((q.shape[0] + 1, 2))
    joint_positions(q, lengths, out)
    return out


@numba.njit(cache=True)
def _interval_error(qa: FloatArray, qb: FloatArray, lengths: FloatArray, centers: FloatArray, radii: FloatArray,
                    eps: float, vmax: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Error and Jacobians of the interval factor; ``centers (S, K, 2)`` at the ``S`` checked sub-steps
    ``w = (s + 1) / S`` of the interval."""
    n = qa.shape[0]
    n_sub, k_obs = centers.shape[0], centers.shape[1]
    m = n + n_sub * n * k_obs
    err = np.zeros(m)
    ha = np.zeros((m, n))
    hb = np.zeros((m, n))
    for j in range(n):
        d = qb[j] - qa[j]
        if d > vmax:
            err[j] = d - vmax
            hb[j, j] = 1.0
            ha[j, j] = -1.0
        elif d < -vmax:
            err[j] = -d - vmax
            hb[j, j] = -1.0
            ha[j, j] = 1.0
    q = np.empty(n)
    row = n
    for s in range(n_sub):
        w = (s + 1.0) / n_sub
        for j in range(n):
            q[j] = qa[j] + w * (qb[j] - qa[j])
        pos = _positions(q, lengths)
        for i in range(n):
            ax, ay, bx, by = pos[i, 0], pos[i, 1], pos[i + 1, 0], pos[i + 1, 1]
            for k in range(k_obs):
                cx, cy = centers[s, k, 0], centers[s, k, 1]
                t = closest_fraction(ax, ay, bx, by, cx, cy)
                clearance, px, py, nx, ny = link_point_gap(ax, ay, bx, by, t, cx, cy, radii[k])
                if clearance < eps:
                    err[row] = eps - clearance
                    # d(error)/dq_j = −n · ∂p/∂q_j (n from the obstacle to the closest point p) for the joints
                    # j <= i that move the point.
                    for j in range(i + 1):
                        jx, jy = joint_jacobian_column(px, py, pos[j, 0], pos[j, 1])
                        g = -(nx * jx + ny * jy)
                        ha[row, j] = (1.0 - w) * g
                        hb[row, j] = w * g
                row += 1
    return err, ha, hb


@numba.njit(cache=True)
def _goal_error(q: FloatArray, lengths: FloatArray, goal: FloatArray) -> tuple[FloatArray, FloatArray]:
    n = q.shape[0]
    pos = _positions(q, lengths)
    err = np.empty(2)
    err[0] = pos[n, 0] - goal[0]
    err[1] = pos[n, 1] - goal[1]
    jac = np.empty((2, n))
    for j in range(n):
        jac[0, j], jac[1, j] = joint_jacobian_column(pos[n, 0], pos[n, 1], pos[j, 0], pos[j, 1])
    return err, jac


@numba.njit(cache=True)
def _ik(seed: FloatArray, goal: FloatArray, lengths: FloatArray, centers: FloatArray, radii: FloatArray,
        eps: float, iterations: int, damping: float) -> FloatArray:
    """Damped-least-squares IK of the end-effector position from ``seed``, with a null-space term pushing links
    out of the obstacles' ``eps`` band (``centers (K, 2)`` static)."""
    n = seed.shape[0]
    q = seed.copy()
    for _ in range(iterations):
        err, jac = _goal_error(q, lengths, goal)
        pinv = np.empty((n, 2))
        damped_two_rows(jac, n, damping, pinv)  # J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹
        dq = np.empty(n)
        for j in range(n):
            dq[j] = -(pinv[j, 0] * err[0] + pinv[j, 1] * err[1])
        # Null-space clearance ascent.
        pos = _positions(q, lengths)
        grad = np.zeros(n)
        for i in range(n):
            ax, ay, bx, by = pos[i, 0], pos[i, 1], pos[i + 1, 0], pos[i + 1, 1]
            for k in range(centers.shape[0]):
                cx, cy = centers[k, 0], centers[k, 1]
                t = closest_fraction(ax, ay, bx, by, cx, cy)
                dist, px, py, nx, ny = link_point_gap(ax, ay, bx, by, t, cx, cy, 0.0)  # radius 0: to the centre
                if dist - radii[k] < eps and dist > 1e-12:
                    for j in range(i + 1):
                        jx, jy = joint_jacobian_column(px, py, pos[j, 0], pos[j, 1])
                        grad[j] -= -(nx * jx + ny * jy) * (eps - dist + radii[k])
        jg0, jg1 = 0.0, 0.0
        for j in range(n):
            jg0 += jac[0, j] * grad[j]
            jg1 += jac[1, j] * grad[j]
        for j in range(n):  # null-space projection (I − J⁺J) of the clearance gradient
            dq[j] += 0.5 * (grad[j] - pinv[j, 0] * jg0 - pinv[j, 1] * jg1)
        step = np.max(np.abs(dq))
        if step > 0.3:
            dq *= 0.3 / step
        q += dq
        if step < 1e-9:
            break
    return q


def interval_error(qa: ArrayLike, qb: ArrayLike, link_lengths: ArrayLike, centers: ArrayLike, radii: ArrayLike,
                   safety_margin: float, max_step: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The interval factor's error ``(n + S n K,)`` and Jacobians with respect to ``qa`` and ``qb``."""
    return _interval_error(np.asarray(qa, np.float64), np.asarray(qb, np.float64),
                           np.asarray(link_lengths, np.float64), np.asarray(centers, np.float64).reshape(
                               np.shape(centers)[0], -1, 2), np.asarray(radii, np.float64).ravel(),
                           float(safety_margin), float(max_step))


def goal_error(q: ArrayLike, link_lengths: ArrayLike, goal: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """End-effector position minus ``goal`` ``(2,)`` and its Jacobian ``(2, n)``."""
    return _goal_error(np.asarray(q, np.float64), np.asarray(link_lengths, np.float64), np.asarray(goal, np.float64))


# ----------------------------------------------------------------------------------------------------------
# Obstacle prediction and the exact check
# ----------------------------------------------------------------------------------------------------------


def predict_centers(centers: FloatArray, velocities: FloatArray, radii: FloatArray, n_steps: int,
                    workspace_half_width: float, keepout: FloatArray | float = 0.0) -> FloatArray:
    """Obstacle centres ``(n_steps + 1, K, 2)`` at env steps ``0 … n_steps``: the env's own motion rule
    (constant velocity, wall and base keep-out bounces)."""
    out = np.empty((n_steps + 1,) + centers.shape)
    c, v = centers[None].astype(np.float64), velocities[None].astype(np.float64)
    r = radii[None].astype(np.float64)
    kout = np.broadcast_to(np.asarray(keepout, np.float64), radii.shape)[None]
    out[0] = c[0]
    for t in range(n_steps):
        c, v = advance_obstacles(c, v, r, workspace_half_width, kout)
        out[t + 1] = c[0]
    return out


def _centers_at(track: FloatArray, times: FloatArray) -> FloatArray:
    """Centres at fractional env-step ``times`` (linear between the predicted steps; held after the last)."""
    times = np.clip(times, 0.0, track.shape[0] - 1)
    low = np.minimum(np.floor(times).astype(np.int64), track.shape[0] - 1)
    high = np.minimum(low + 1, track.shape[0] - 1)
    frac = (times - low)[:, None, None]
    return track[low] * (1 - frac) + track[high] * frac


def _interpolate(states: FloatArray, per_interval: int) -> FloatArray:
    """``states (T + 1, n)`` resampled at ``per_interval`` points per interval: ``(T · per_interval + 1, n)``."""
    w = (np.arange(per_interval) / per_interval)[None, :, None]
    inner = states[:-1, None, :] * (1 - w) + states[1:, None, :] * w
    return np.concatenate((inner.reshape(-1, states.shape[1]), states[-1:]), axis=0)


def trajectory_clearance(configs: FloatArray, link_lengths: FloatArray, centers: FloatArray, radii: FloatArray
                         ) -> FloatArray:
    """Smallest link clearance ``(M,)`` of each configuration ``(M, n)`` against its obstacles ``(M, K, 2)``."""
    if radii.size == 0:
        return np.full(configs.shape[0], np.inf)
    positions = joint_positions_batch(configs, link_lengths)
    clear = clearances_batch(positions, centers, np.broadcast_to(radii, centers.shape[:2]))
    return clear.min(axis=(1, 2))


# ----------------------------------------------------------------------------------------------------------
# The planner
# ----------------------------------------------------------------------------------------------------------


def _key(t: int) -> int:
    return gtsam.symbol("q", t)


class _Problem:
    """One planning problem: its factor graph and the exact certificate."""

    def __init__(self, q0: FloatArray, goal: FloatArray, track: FloatArray, radii: FloatArray, lengths: FloatArray,
                 config: PlannerConfig) -> None:
        self.q0, self.goal, self.track, self.radii, self.lengths, self.config = q0, goal, track, radii, lengths, config
        n, k = q0.shape[0], radii.shape[0]
        sps = config.steps_per_state
        self.n_sub = config.check_resolution * sps  # the certificate's points: what is checked is optimised
        vmax = config.speed_fraction * config.max_joint_speed * sps
        eps = config.safety_margin
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.PriorFactorVector(_key(0), q0, gtsam.noiseModel.Isotropic.Sigma(n, config.prior_sigma)))
        smooth = gtsam.noiseModel.Isotropic.Sigma(n, config.smooth_sigma)
        zero = np.zeros(n)
        sigmas = np.concatenate((np.full(n, config.hinge_sigma), np.full(self.n_sub * n * k, config.hinge_sigma)))
        hinge_noise = gtsam.noiseModel.Diagonal.Sigmas(sigmas)
        for t in range(config.n_intervals):
            graph.add(gtsam.BetweenFactorVector(_key(t), _key(t + 1), zero, smooth))
            times = t * sps + sps * (np.arange(1, self.n_sub + 1) / self.n_sub)
            sub_centers = np.ascontiguousarray(_centers_at(track, times)) if k else np.zeros((self.n_sub, 0, 2))
            graph.add(gtsam.CustomFactor(hinge_noise, [_key(t), _key(t + 1)],
                                         _interval_callback(sub_centers, radii, lengths, eps, vmax)))
        graph.add(gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(2, config.goal_sigma), [_key(config.n_intervals)],
                                     _goal_callback(goal, lengths)))
        self.graph = graph

    def values(self, states: FloatArray) -> gtsam.Values:
        values = gtsam.Values()
        for t, q in enumerate(states):
            values.insert(_key(t), np.ascontiguousarray(q, dtype=np.float64))
        return values

    def states(self, values: gtsam.Values) -> FloatArray:
        return np.array([values.atVector(_key(t)) for t in range(self.config.n_intervals + 1)])

    def certificate(self, states: FloatArray) -> tuple[bool, bool, bool, float, float]:
        """(collision_free, goal_reached, speed_ok, goal_error, min_clearance) by the exact fine check."""
        config = self.config
        sps, res = config.steps_per_state, config.check_resolution
        steps = _interpolate(states, sps)
        fine = _interpolate(steps, res)
        if self.radii.size:
            times = np.arange(fine.shape[0]) / res
            clearance = float(trajectory_clearance(fine, self.lengths, _centers_at(self.track, times),
                                                   self.radii).min())
        else:
            clearance = math.inf
        speed_ok = bool(np.all(np.abs(np.diff(steps, axis=0)) <= config.max_joint_speed + 1e-9))
        end = joint_positions_batch(states[-1:], self.lengths)[0, -1]
        error = float(np.hypot(*(end - self.goal)))
        finite = bool(np.all(np.isfinite(states)))
        return (finite and clearance > 0.0), (finite and error <= config.goal_tolerance), speed_ok, error, clearance


def _interval_callback(centers: FloatArray, radii: FloatArray, lengths: FloatArray, eps: float, vmax: float) -> Any:
    def error(this: gtsam.CustomFactor, values: gtsam.Values, jacobians: Any) -> FloatArray:
        keys = this.keys()
        err, ha, hb = _interval_error(values.atVector(keys[0]), values.atVector(keys[1]), lengths, centers, radii,
                                      eps, vmax)
        if jacobians is not None:
            jacobians[0] = ha
            jacobians[1] = hb
        return err

    return error


def _goal_callback(goal: FloatArray, lengths: FloatArray) -> Any:
    def error(this: gtsam.CustomFactor, values: gtsam.Values, jacobians: Any) -> FloatArray:
        err, jac = _goal_error(values.atVector(this.keys()[0]), lengths, goal)
        if jacobians is not None:
            jacobians[0] = jac
        return err

    return error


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


def _check_inputs(q0: ArrayLike, goal: ArrayLike, centers: ArrayLike, velocities: ArrayLike | None, radii: ArrayLike,
                  n_joints: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    q = np.asarray(q0, dtype=np.float64)
    if q.shape != (n_joints,) or not np.all(np.isfinite(q)):
        raise ValueError(f"q0 must be {n_joints} finite numbers, got {q0!r}")
    g = np.asarray(goal, dtype=np.float64)
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise ValueError(f"goal must be 2 finite numbers, got {goal!r}")
    c = np.asarray(centers, dtype=np.float64)
    c = c.reshape(0, 2) if c.size == 0 else c
    if c.ndim != 2 or c.shape[1] != 2 or not np.all(np.isfinite(c)):
        raise ValueError(f"centers must be finite with shape (K, 2), got shape {c.shape}")
    v = np.zeros_like(c) if velocities is None else np.asarray(velocities, dtype=np.float64).reshape(c.shape)
    if not np.all(np.isfinite(v)):
        raise ValueError("velocities must be finite")
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if r.shape != (c.shape[0],) or not np.all(np.isfinite(r)) or np.any(r < 0):
        raise ValueError(f"radii must be {c.shape[0]} finite numbers >= 0, got {radii!r}")
    return q, g, c, v, r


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
    if keepout is None:
        keepout = keepout_radii(centers, radii, config.base_keepout) if radii.size else np.zeros(0)
    moving = bool(np.any(velocities != 0))
    track = predict_centers(centers, velocities, radii, config.n_steps, config.workspace_half_width,
                            np.asarray(keepout, np.float64)) if moving else np.repeat(centers[None],
                                                                                      config.n_steps + 1, axis=0)
    problems: dict[int, _Problem] = {}

    def problem_for(n_intervals: int) -> _Problem:
        if n_intervals not in problems:
            problems[n_intervals] = _Problem(q0, goal, track[: n_intervals * config.steps_per_state + 1], radii,
                                             lengths, config.with_(n_intervals=n_intervals))
        return problems[n_intervals]

    full = config.n_intervals
    problem = problem_for(full)

    # Initialisations: straight lines in joint space to IK solutions (the shortest way round each joint), each
    # over the horizon it needs (``horizon_slack`` times the time at the speed limit), or the full one.
    rng = np.random.default_rng(config.seed)
    # The goal configuration is pushed clear of every obstacle position over the horizon (the arrival time is
    # not known yet; a moving obstacle must not sweep the arm at the goal).
    goal_centers = np.ascontiguousarray(track[::IK_TRACK_STRIDE].reshape(-1, 2)) if moving else np.ascontiguousarray(
        track[-1])
    goal_radii = np.tile(radii, track[::IK_TRACK_STRIDE].shape[0]) if moving else radii
    vmax_interval = config.speed_fraction * config.max_joint_speed * config.steps_per_state
    candidates: list[tuple[str, FloatArray, int]] = []  # (name, end configuration or states, horizon)
    if warm_start is not None:
        warm = np.asarray(warm_start, dtype=np.float64)
        if warm.shape == (full + 1, lengths.shape[0]) and np.all(np.isfinite(warm)):
            warm = warm.copy()
            warm[0] = q0
            candidates.append(("warm_start", warm, full))
    for name, seed in _ik_seeds(q0, goal, rng, config.n_initialisations):
        q_goal = _ik(seed, goal, lengths, goal_centers, goal_radii, config.safety_margin, 200, 0.05)
        q_goal = q0 + wrap_angle(q_goal - q0)
        needed = math.ceil(config.horizon_slack * float(np.max(np.abs(q_goal - q0))) / vmax_interval)
        horizon = int(np.clip(needed, config.min_intervals, full)) if config.adaptive_horizon else full
        candidates.append((name, q_goal, horizon))
    candidates.append(("hold", q0.copy(), full))

    def initial_states(index: int, horizon: int) -> FloatArray:
        name, value, _ = candidates[index]
        if name == "warm_start":
            return value
        w = np.linspace(0.0, 1.0, horizon + 1)[:, None]
        return q0 + w * (value - q0)

    # Most promising first: the full-horizon graph's error at each initialisation.
    initial = [(problem.graph.error(problem.values(initial_states(i, full))), i) for i in range(len(candidates))]
    order = [i for _, i in sorted(initial)]
    warm_first = bool(candidates) and candidates[0][0] == "warm_start"
    if warm_first:
        order = [0] + [i for i in order if i != 0]
    order = order[: config.n_initialisations + (1 if warm_first else 0)]

    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(config.max_iterations)
    params.setRelativeErrorTol(1e-4)
    params.setAbsoluteErrorTol(1e-6)
    best: tuple[tuple[int, float], FloatArray, tuple[bool, bool, bool, float, float], float, str] | None = None
    iterations = 0
    tried = 0
    for index in order:
        if iterations >= config.max_total_iterations:
            break
        name = candidates[index][0]
        tried += 1
        horizons = [candidates[index][2]] + ([full] if candidates[index][2] < full else [])
        feasible = False
        for horizon in horizons:  # the short horizon first; the full one if it fails collision-free
            sub = problem_for(horizon)
            optimizer = gtsam.LevenbergMarquardtOptimizer(sub.graph, sub.values(initial_states(index, horizon)),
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
                best = (rank, solution, cert, cost, name)
            if feasible or not cert[0]:  # more time helps a plan that is too fast, rarely one that collides
                break
        if feasible and config.stop_at_first_feasible:
            break
    if best is None:  # every start failed numerically: report the straight line, certified
        solution = initial_states(order[0], full)
        best = ((3, math.inf), solution, problem.certificate(solution), math.inf, candidates[order[0]][0])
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



# ----------------------------------------------------------------------------------------------------------
# The exact check of any trajectory (the closed-loop certificate's)
# ----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrajectoryCheck:
    """The exact check of a joint trajectory given at env steps (:func:`check_trajectory`).

    Attributes:
        steps: the checked trajectory ``(S + 1, n)`` (joint angles at env steps ``0 … S``, unwrapped).
        feasible: ``collision_free and goal_reached and speed_ok and starts_at_q0``.
        collision_free: no link touches an obstacle at ``check_resolution`` points per env step (joints linear
            between env steps, obstacles moved by the env's rule).
        goal_reached: the last state's end-effector is within ``goal_tolerance`` of the goal.
        speed_ok: no joint moves more than ``max_joint_speed`` in one env step.
        starts_at_q0: the first state is the instance's start.
        goal_error, min_clearance: end-effector distance to the goal at the end; smallest clearance checked.
    """

    steps: FloatArray = field(repr=False)
    feasible: bool
    collision_free: bool
    goal_reached: bool
    speed_ok: bool
    starts_at_q0: bool
    goal_error: float
    min_clearance: float

    @property
    def n_steps(self) -> int:
        return int(self.steps.shape[0] - 1)


def check_trajectory(
    steps: ArrayLike,
    instance: Instance,
    link_lengths: Sequence[float] | ArrayLike = (2.0,) * 6,
    max_joint_speed: float = 0.2,
    goal_tolerance: float = 0.05,
    check_resolution: int = 4,
    workspace_half_width: float = 15.0,
    base_keepout: float = 1.0,
) -> TrajectoryCheck:
    """Check a trajectory ``steps (S + 1, n)`` at env steps against an instance, with the planner's exact
    certificate: ``check_resolution`` points per env step (linear in joint space between steps, as the env moves
    the joints), every link against every obstacle moved by the env's own rule (:func:`predict_centers`: constant
    velocity, wall and base keep-out bounces, keep-out radii from ``base_keepout``), the joint-speed limit at every
    step, and the end within ``goal_tolerance`` of the goal. ``steps[0]`` must be ``instance.q0`` (mod 2π).

    A trajectory that passes is a certificate: it proves the instance solvable (whatever produced it). Angles may
    be wrapped: each step's change is taken mod 2π (``max_joint_speed < π``), so a wrapped trajectory is unwrapped
    before the check."""
    lengths = np.asarray(link_lengths, dtype=np.float64)
    q = np.asarray(steps, dtype=np.float64)
    n = lengths.shape[0]
    if q.ndim != 2 or q.shape[1] != n or q.shape[0] < 1 or not np.all(np.isfinite(q)):
        raise ValueError(f"steps must be a finite (S + 1, {n}) array, got shape {q.shape}")
    for name, value in (("max_joint_speed", max_joint_speed), ("goal_tolerance", goal_tolerance),
                        ("workspace_half_width", workspace_half_width)):
        validation.number_in_range(name, value, 0.0)
    if max_joint_speed >= math.pi:
        raise ValueError(f"max_joint_speed must be < pi (steps are unwrapped), got {max_joint_speed!r}")
    validation.integer_in_range("check_resolution", check_resolution, 1)
    q0, goal, centers, velocities, radii = _check_inputs(instance.q0, instance.goal, instance.centers,
                                                         instance.velocities, instance.radii, n)
    # Unwrap: the executed motion is the short way round (|Δq| <= max_joint_speed < π).
    q = q[0] + np.concatenate((np.zeros((1, n)), np.cumsum(wrap_angle(np.diff(q, axis=0)), axis=0)))
    starts = bool(np.max(np.abs(wrap_angle(q[0] - q0))) <= 1e-9)
    speed_ok = bool(np.all(np.abs(np.diff(q, axis=0)) <= max_joint_speed + 1e-9))
    res = int(check_resolution)
    if radii.size:
        keepout = keepout_radii(centers, radii, base_keepout)
        track = predict_centers(centers, velocities, radii, q.shape[0] - 1, workspace_half_width, keepout)
        fine = _interpolate(q, res)
        times = np.arange(fine.shape[0]) / res
        clearance = float(trajectory_clearance(fine, lengths, _centers_at(track, times), radii).min())
    else:
        clearance = math.inf
    end = joint_positions_batch(q[-1:], lengths)[0, -1]
    error = float(np.hypot(*(end - goal)))
    collision_free, reached = clearance > 0.0, error <= goal_tolerance
    return TrajectoryCheck(steps=q, feasible=bool(collision_free and reached and speed_ok and starts),
                           collision_free=bool(collision_free), goal_reached=bool(reached), speed_ok=speed_ok,
                           starts_at_q0=starts, goal_error=error, min_clearance=clearance)
