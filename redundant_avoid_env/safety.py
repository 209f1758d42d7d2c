"""A predictive safety shield: the compiled check that keeps any proposed command out of the obstacles' way.

A policy proposes a normalized joint command ``d`` (``[-1, 1]`` per joint, in units of ``max_joint_speed``). The
shield predicts every obstacle ``H`` steps ahead by the env's own motion rule (:func:`.kernels.advance_obstacle`:
constant velocity, wall and base keep-out bounces) and scores a command ``u`` by the arm's smallest link clearance
over those ``H`` steps, for the better of two ways to go on after ``u``: holding ``u`` (an evasive sweep), or
standing still after one step of it (what matters when the obstacles are slow or static)::

    score(u) = max over {hold, stop} of  min_{t = 1..H} [ clearance(q_t, obstacles at t) + slope · (t − 1) ]

(``slope`` discounts far steps: the command can still change before then). If ``score(d) >= margin`` the proposal
passes unchanged. Otherwise the shield picks, among a fixed set of candidate commands (the proposal, the
controller's own command, standing still, half the proposal, a fixed spread of commands and perturbations of the
proposal), the one closest to ``d`` whose score reaches the margin, or the best-scoring one if none does.

It is deterministic (the candidate set is fixed by a seed at construction) and Markov: it reads only the present
state, which the observation carries. Used by :class:`agents.policies.shield.ShieldedPolicy`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ._jit import njit
from .arrays import clip
from .kernels import advance_obstacle, joint_positions, link_gap

__all__ = ["candidate_spread", "shield_commands"]


def candidate_spread(n_joints: int, n_commands: int = 48, seed: int = 0) -> NDArray[np.float64]:
    """The shield's fixed spread of ``(n_commands, n_joints)`` normalized commands, uniform in ``[-1, 1]``."""
    if n_joints < 1 or n_commands < 8:
        raise ValueError(f"n_joints must be >= 1 and n_commands >= 8, got {n_joints}, {n_commands}")
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n_commands, n_joints))


@njit(cache=True, error_model="numpy")
def _clearance_along(q, u, moving_steps, track, radii, active, lengths, max_joint_speed, slope, qn, pos
                     ):  # pragma: no cover - compiled
    """``min_t [clearance_t + slope · (t − 1)]`` over ``track (H, K, 2)`` when the arm moves with ``u`` for
    ``moving_steps`` steps and then stands still."""
    n = q.shape[0]
    best = np.inf
    for t in range(track.shape[0]):
        if t < moving_steps:
            for j in range(n):
                qn[j] = q[j] + (t + 1) * max_joint_speed * u[j]
            joint_positions(qn, lengths, pos)
        low = np.inf
        for link in range(n):
            for k in range(track.shape[1]):
                if active[k]:
                    low = min(low, link_gap(pos, link, track[t, k, 0], track[t, k, 1], radii[k]))
        best = min(best, low + slope * t)
    return best


@njit(cache=True, error_model="numpy")
def _score(q, u, track, radii, active, lengths, max_joint_speed, slope, margin, qn, pos
           ):  # pragma: no cover - compiled
    """``score(u)`` of the module docstring for one row (the better of the two continuations after ``u``), or,
    when holding ``u`` already reaches ``margin``, that lower bound of it: the shield only asks whether a score
    reaches the margin, and compares the exact values of the ones that do not. Holding is scored first because
    most proposals pass on it (the stop continuation then costs nothing)."""
    hold = _clearance_along(q, u, track.shape[0], track, radii, active, lengths, max_joint_speed, slope, qn, pos)
    if hold >= margin:
        return hold
    stop = _clearance_along(q, u, 1, track, radii, active, lengths, max_joint_speed, slope, qn, pos)
    return max(hold, stop)


@njit(cache=True, error_model="numpy")
def shield_rows(q, proposal, command, centers, velocities, radii, active, keepout, lengths, max_joint_speed,
                half_width, spread, horizon, margin, slope, out, replaced):  # pragma: no cover - compiled
    """The shield over ``N`` rows: ``q/proposal/command (N, n)``, obstacles ``(N, K, ...)``, ``spread (C, n)``;
    writes the commands to apply into ``out (N, n)`` and whether each row's proposal was replaced into
    ``replaced (N,)``."""
    n_rows, n = q.shape
    k_obs = centers.shape[1]
    n_spread = spread.shape[0]
    n_perturbed = min(8, n_spread)
    n_cand = 4 + n_spread + n_perturbed
    track = np.empty((horizon, k_obs, 2))
    qn = np.empty(n)
    pos = np.empty((n + 1, 2))
    u = np.empty(n)
    for i in range(n_rows):
        for k in range(k_obs):
            cx, cy, vx, vy = centers[i, k, 0], centers[i, k, 1], velocities[i, k, 0], velocities[i, k, 1]
            for t in range(horizon):
                cx, cy, vx, vy = advance_obstacle(cx, cy, vx, vy, radii[i, k], half_width, keepout[i, k])
                track[t, k, 0] = cx
                track[t, k, 1] = cy
        for j in range(n):
            out[i, j] = proposal[i, j]
        replaced[i] = False
        # The proposal is the first candidate, scored once: if unsafe, it stays the fallback (the best-scoring
        # one) until another candidate scores higher; a NaN score (NaN input) is replaced like any unsafe one.
        score = _score(q[i], proposal[i], track, radii[i], active[i], lengths, max_joint_speed, slope, margin, qn,
                       pos)
        if score >= margin:
            continue
        replaced[i] = True
        best_score = score if score == score else -np.inf
        best_safe = np.inf  # distance to the proposal of the closest safe candidate
        found_safe = False
        for c in range(1, n_cand):
            for j in range(n):
                if c == 1:
                    u[j] = command[i, j]
                elif c == 2:
                    u[j] = 0.0
                elif c == 3:
                    u[j] = 0.5 * proposal[i, j]
                elif c < 4 + n_spread:
                    u[j] = spread[c - 4, j]
                else:
                    u[j] = min(max(proposal[i, j] + 0.5 * spread[c - 4 - n_spread, j], -1.0), 1.0)
            dist = 0.0
            for j in range(n):
                dist += (u[j] - proposal[i, j]) ** 2
            if found_safe and not dist < best_safe:
                continue  # it could not be chosen, safe or not: no need to score it
            s = _score(q[i], u, track, radii[i], active[i], lengths, max_joint_speed, slope, margin, qn, pos)
            if s >= margin:
                if dist < best_safe:
                    best_safe = dist
                    found_safe = True
                    for j in range(n):
                        out[i, j] = u[j]
            elif not found_safe and s > best_score:
                best_score = s
                for j in range(n):
                    out[i, j] = u[j]


def shield_commands(q: NDArray[np.float64], proposal: NDArray[np.float64], command: NDArray[np.float64],
                    centers: NDArray[np.float64], velocities: NDArray[np.float64], radii: NDArray[np.float64],
                    active: NDArray[np.bool_], keepout: NDArray[np.float64], lengths: NDArray[np.float64],
                    max_joint_speed: float, half_width: float, spread: NDArray[np.float64], horizon: int,
                    margin: float, slope: float) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The shield's commands ``(N, n)`` and the rows whose proposal it replaced ``(N,)`` (see the module
    docstring; commands are normalized, ``[-1, 1]``)."""
    f8 = np.float64
    q, proposal, command = (np.ascontiguousarray(a, dtype=f8) for a in (q, proposal, command))
    n_rows, n = q.shape
    out = np.empty((n_rows, n))
    replaced = np.zeros(n_rows, dtype=np.bool_)
    shield_rows(q, clip(proposal, -1.0, 1.0), command, np.ascontiguousarray(centers, dtype=f8),
                np.ascontiguousarray(velocities, dtype=f8), np.ascontiguousarray(radii, dtype=f8),
                np.ascontiguousarray(active, dtype=np.bool_), np.ascontiguousarray(keepout, dtype=f8),
                np.ascontiguousarray(lengths, dtype=f8), float(max_joint_speed), float(half_width),
                np.ascontiguousarray(spread, dtype=f8), int(horizon), float(margin), float(slope), out, replaced)
    return out, replaced
