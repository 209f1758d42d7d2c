"""The task's one pass over the rows: load or step, reward and observation (:func:`task_update`, its arrays grouped
in :class:`TaskStarts`, :class:`TaskScene`, :class:`TaskSettings` and :class:`TaskState`), and the batch entry
points of the look-ahead clearance and the link features."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ._compile import _jit, _row, borrowed, keep_alive
from .controller import controller_rows, smooth_lambda
from .geometry import joint_positions_at, wrap_angle
from .observation import link_features_row, observe_rows
from .obstacles import advance_obstacle, look_ahead_clearance, report_points_clearance
from .reward import reward_terms
from .settings import (
    ACTION_CONTROLLER,
    ACTION_RESIDUAL,
    B_COLLIDED,
    B_COLLISION,
    B_REACHED,
    B_SUCCESS,
    B_TERMINATED,
    F_COST,
    F_EPISODE_MIN,
    F_GOAL_DISTANCE,
    F_LAMBDA,
    F_MIN_CLEARANCE,
    F_PATH_LENGTH,
    F_REWARD,
    F_TERMS,
    I_CRITICAL_LINK,
    I_CRITICAL_OBSTACLE,
    I_ELAPSED,
    I_N_COLLISIONS,
    J_COMMAND,
    J_CONTROLLER_ACTION,
    J_JOINT_VELOCITY,
    J_Q,
    REWARD_TERMS,
    T_ACTION_MODE,
    T_BASE_KEEPOUT,
    T_COLLISION_RULE,
    T_GATE,
    T_GATE_HIGH,
    T_GATE_LOW,
    T_HALF_WIDTH,
    T_MAX_JOINT_SPEED,
    T_PROXIMITY_MARGIN,
    T_REPORT_DISTANCE,
    T_RESIDUAL_SCALE,
    T_TERMINATE,
    T_TOLERANCE,
    T_WRAP,
)


class TaskStarts(NamedTuple):
    """The instances rows start: on a load, or the vector env's autoreset rows within a step (then empty arrays)."""

    rows: NDArray[np.int64]  # (R,) the rows that start
    q0: NDArray[np.float64]  # (R, n)
    goal: NDArray[np.float64]  # (R, 2)
    centers: NDArray[np.float64]  # (R, K, 2)
    velocities: NDArray[np.float64]  # (R, K, 2)
    radii: NDArray[np.float64]  # (R, K)
    counts: NDArray[np.int64]  # (R,) obstacles in use


class TaskScene(NamedTuple):
    """What each row's start sets and its steps read (written in place by a start): ``(N, ...)``."""

    goal: NDArray[np.float64]  # (N, 2)
    radii: NDArray[np.float64]  # (N, K)
    active: NDArray[np.bool_]  # (N, K) the slot holds an obstacle
    keepout: NDArray[np.float64]  # (N, K) base keep-out radius of its bounce (0: none)


class TaskSettings(NamedTuple):
    """The task's fixed arrays."""

    lengths: NDArray[np.float64]  # (n,) link lengths
    controller: NDArray[np.float64]  # (N_CONTROLLER_PARAMS,) settings.controller_params
    task: NDArray[np.float64]  # (N_TASK_PARAMS,) indexed by the T_* constants
    weights: NDArray[np.float64]  # (len(REWARD_TERMS),) reward weights
    obs_low: NDArray[np.float32]  # (D,) observation bounds
    obs_high: NDArray[np.float32]  # (D,)


class TaskState(NamedTuple):
    """The state packs a pass reads (``old``) and writes (``new``); rows named by the ``J_*``, ``F_*``, ``I_*``,
    ``B_*`` constants. (The old state's ``points``, ``link_clearances`` and ``obs`` are not read.)"""

    positions: NDArray[np.float64]  # (N, n + 1, 2)
    joints: NDArray[np.float64]  # (4, N, n)
    floats: NDArray[np.float64]  # (N_FLOAT_ROWS, N)
    ints: NDArray[np.int64]  # (4, N)
    points: NDArray[np.float64]  # (2, N, 2) critical point, avoiding direction
    link_clearances: NDArray[np.float64]  # (N, n, K)
    moved: NDArray[np.float64]  # (2, N, K, 2) obstacle centres, velocities
    bools: NDArray[np.bool_]  # (5, N)
    obs: NDArray[np.float32]  # (N, D)


def task_update(load: bool, starts: TaskStarts, action: NDArray[np.float64], scene: TaskScene,
                settings: TaskSettings, old: TaskState, new: TaskState) -> None:
    """``BatchedTask``'s load (``load=True``: ``old`` is ``new``, ``action`` unused) or step, observation included:
    :func:`task_rows` over the grouped arrays."""
    # The compiled pass takes its arrays flat, here, its one call site: numba types a NamedTuple argument in Python
    # on every call, which doubles the dispatch time of as many plain arrays (measured 28 vs 13 us for 18 arrays),
    # and this runs once per env step.
    task_rows(load, *starts, action, *scene, *settings, old.positions, old.joints, old.floats, old.ints, old.moved,
              old.bools, *new)


@_row
def start_row(i, src, n, k_obs, wrap, t, q0, goal0, centers0, velocities0, radii0, counts, new_q, goal, new_c, new_v,
              radii, active, keepout):  # pragma: no cover - compiled
    """Row ``i`` starts instance ``src``: its joints, goal and obstacles (slots past ``counts[src]`` empty, inactive),
    written in place, and each obstacle's base keep-out radius."""
    for j in range(n):
        new_q[i, j] = wrap_angle(q0[src, j]) if wrap else q0[src, j]
    goal[i, 0] = goal0[src, 0]
    goal[i, 1] = goal0[src, 1]
    for k in range(k_obs):
        inside = k < counts[src]
        new_c[i, k, 0] = centers0[src, k, 0] if inside else 0.0
        new_c[i, k, 1] = centers0[src, k, 1] if inside else 0.0
        new_v[i, k, 0] = velocities0[src, k, 0] if inside else 0.0
        new_v[i, k, 1] = velocities0[src, k, 1] if inside else 0.0
        radii[i, k] = radii0[src, k] if inside else 0.0
        active[i, k] = inside
        # Never larger than the start distance, so that no obstacle jumps at its first step.
        cx = new_c[i, k, 0]
        cy = new_c[i, k, 1]
        limit = min(radii[i, k] + t[T_BASE_KEEPOUT], math.sqrt(cx * cx + cy * cy))
        keepout[i, k] = limit if (inside and t[T_BASE_KEEPOUT] > 0) else 0.0


@_row
def step_row(i, n, k_obs, mode, mjs, wrap, t, action, q, prev_jv, centers, velocities, radii, active, keepout,
             lengths, old_floats, joints, new_q, new_c, new_v, next_q, next_pos):  # pragma: no cover - compiled
    """Row ``i`` steps: the action through the residual gate into the command, the joints moved by it, the obstacles
    by their motion rule. Returns the action's sum of squares (the action penalty's)."""
    # The residual gate, on the present state: the agent changes the command only where it opens.
    gate = 1.0
    if mode == ACTION_RESIDUAL and t[T_GATE] == 1.0:
        gate = min(max(old_floats[F_LAMBDA, i], 0.0), 1.0)
    elif mode == ACTION_RESIDUAL and t[T_GATE] == 2.0:
        ahead = look_ahead_clearance(q, prev_jv, centers, velocities, radii, active, i, lengths, mjs,
                                     next_q, next_pos)
        gate = smooth_lambda(ahead, t[T_GATE_LOW], t[T_GATE_HIGH])
    act_sq = 0.0
    for j in range(n):
        a = min(max(action[i, j], -1.0), 1.0)
        if gate != 1.0:
            a = min(max(a * gate, -1.0), 1.0)
        c = min(max(prev_jv[i, j] / mjs, -1.0), 1.0)
        joints[J_CONTROLLER_ACTION, i, j] = c
        if mode == ACTION_RESIDUAL:
            cmd = min(max(c + t[T_RESIDUAL_SCALE] * a, -1.0), 1.0)
        elif mode == ACTION_CONTROLLER:
            cmd = prev_jv[i, j]
        else:
            cmd = a
        joints[J_COMMAND, i, j] = cmd
        stepped = q[i, j] + (cmd if mode == ACTION_CONTROLLER else mjs * cmd)
        new_q[i, j] = wrap_angle(stepped) if wrap else stepped
        act_sq = a * a if j == 0 else act_sq + a * a
    for k in range(k_obs):
        mx, my, vx, vy = advance_obstacle(centers[i, k, 0], centers[i, k, 1], velocities[i, k, 0],
                                          velocities[i, k, 1], radii[i, k] if active[i, k] else 0.0,
                                          t[T_HALF_WIDTH], keepout[i, k])
        new_c[i, k, 0] = mx
        new_c[i, k, 1] = my
        new_v[i, k, 0] = vx
        new_v[i, k, 1] = vy
    return act_sq


@_row
def row_clearance(i, n, k_obs, report_rule, t, pos, new_c, radii, active, lclr, link_low):  # pragma: no cover
    """Row ``i``'s collision flag and least clearance (by the segments, or the report's points), and each link's
    least clearance into ``link_low (n,)``."""
    low_all = np.inf
    for j in range(n):
        low_j = np.inf
        for k in range(k_obs):
            if lclr[i, j, k] < low_j:
                low_j = lclr[i, j, k]
        link_low[j] = low_j
        if low_j < low_all:
            low_all = low_j
    if report_rule:
        hit, low_all = report_points_clearance(pos, new_c, radii, active, i, t[T_REPORT_DISTANCE])
    else:
        hit = low_all < 0
    return hit, low_all


@_row
def start_episode_row(i, n, load, hit, low_all, joints, floats, ints, bools, terms):  # pragma: no cover - compiled
    """Row ``i``'s episode counters at a start; within a step (not ``load``) also its step outputs, zeroed. A start
    in collision counts: the strict protocol never samples one, a pinned instance may."""
    ints[I_ELAPSED, i] = 0
    floats[F_PATH_LENGTH, i] = 0.0
    for j in range(n):
        joints[J_COMMAND, i, j] = 0.0
    floats[F_EPISODE_MIN, i] = low_all
    bools[B_COLLIDED, i] = hit
    ints[I_N_COLLISIONS, i] = 1 if hit else 0
    if not load:  # a start within a step: nothing of a step happened
        for j in range(n):
            joints[J_CONTROLLER_ACTION, i, j] = 0.0
        for term in range(terms.shape[0]):
            floats[F_TERMS + term, i] = 0.0
        floats[F_REWARD, i] = 0.0
        floats[F_COST, i] = 0.0
        bools[B_COLLISION, i] = False
        bools[B_REACHED, i] = False
        bools[B_TERMINATED, i] = False
        bools[B_SUCCESS, i] = False


@_row
def step_episode_row(i, n, distance, got, hit, low_all, act_sq, t, w, link_low, pos, old_pos, old_joints,
                     old_floats, old_ints, old_bools, joints, floats, ints, bools, terms):  # pragma: no cover
    """Row ``i``'s episode counters after a step, its reward terms and reward, cost and step flags."""
    elapsed = old_ints[I_ELAPSED, i] + 1
    ints[I_ELAPSED, i] = elapsed
    ints[I_N_COLLISIONS, i] = old_ints[I_N_COLLISIONS, i] + (1 if hit else 0)
    collided = old_bools[B_COLLIDED, i] or hit
    bools[B_COLLIDED, i] = collided
    floats[F_EPISODE_MIN, i] = min(old_floats[F_EPISODE_MIN, i], low_all)
    ddx = pos[i, n, 0] - old_pos[i, n, 0]
    ddy = pos[i, n, 1] - old_pos[i, n, 1]
    floats[F_PATH_LENGTH, i] = old_floats[F_PATH_LENGTH, i] + math.sqrt(ddx * ddx + ddy * ddy)
    ch_sq = 0.0
    for j in range(n):
        ch = joints[J_COMMAND, i, j] - old_joints[J_COMMAND, i, j]
        ch_sq = ch * ch if j == 0 else ch_sq + ch * ch
    reward = reward_terms(w, old_floats[F_GOAL_DISTANCE, i], distance, got, hit, act_sq / n, elapsed,
                          ch_sq / n, link_low, t[T_PROXIMITY_MARGIN], terms)
    for term in range(terms.shape[0]):
        floats[F_TERMS + term, i] = terms[term]
    floats[F_REWARD, i] = reward
    floats[F_COST, i] = 1.0 if hit else 0.0
    bools[B_COLLISION, i] = hit
    bools[B_REACHED, i] = got
    bools[B_TERMINATED, i] = got or (t[T_TERMINATE] != 0.0 and hit)
    bools[B_SUCCESS, i] = got and not collided


@_jit
def task_rows(load, rows, q0, goal0, centers0, velocities0, radii0, counts, action,
                goal, radii, active, keepout, lengths, p, t, w, low, high,
                old_pos, old_joints, old_floats, old_ints, old_moved, old_bools,
                pos, joints, floats, ints, points, lclr, moved, bools, obs):  # pragma: no cover - compiled
    """:func:`task_update`'s compiled pass, its arguments flat in its groups' order: :class:`TaskStarts`, ``action``,
    :class:`TaskScene`, :class:`TaskSettings`, the old :class:`TaskState` (without ``points``, ``link_clearances``,
    ``obs``) and the new one.

    ``load=True``: rows ``rows`` start the instances ``q0 (R, n)``, ``goal0 (R, 2)``, ``centers0/velocities0
    (R, K, 2)``, ``radii0 (R, K)`` with ``counts (R,)`` obstacles each, written in place (the ``old_*`` packs are
    the new ones; ``goal``, ``radii``, ``active``, ``keepout`` are written too). ``load=False``: every row steps
    from the ``old_*`` packs into the new ones, except the rows ``rows``, which start their instances as a load
    does (the vector env's autoreset in the same pass; their action is ignored, their reward terms, reward, cost and
    step flags are 0). Packs (rows named by the ``J_*``, ``F_*``, ``I_*``, ``B_*``
    constants): ``pos (N, n + 1, 2)``, ``joints (4, N, n)``, ``floats (N_FLOAT_ROWS, N)``, ``ints (4, N)``,
    ``points = (critical_point, avoid_direction)``, ``lclr (N, n, K)``, ``moved = (centers, velocities)``,
    ``bools (5, N)``, ``obs (N, D)`` float32."""
    # Two row loops around the controller pass (one call: its buffers bound once, not per row), each row's work in
    # the inlined row functions above: the new state (start_row or step_row, then its joint positions), then its
    # clearance, episode counters and reward (row_clearance, then start_episode_row or step_episode_row).
    n = old_joints.shape[2]
    k_obs = radii.shape[1]
    mode = t[T_ACTION_MODE]
    mjs = t[T_MAX_JOINT_SPEED]
    wrap = t[T_WRAP] != 0.0
    report_rule = t[T_COLLISION_RULE] != 0.0
    has_vel = k_obs >= 0  # a run-time True: one compiled specialization of controller_rows for both callers
    n_rows = rows.shape[0] if load else goal.shape[0]
    # Work buffers; then every array the row loops touch as borrowed views (see ``borrowed``).
    work = (np.empty(n), np.empty((n + 1, 2)), np.empty(n), np.empty(len(REWARD_TERMS)), np.zeros(n_rows),
            np.arange(n_rows), np.full(0 if load else n_rows, -1))
    next_q, next_pos, link_low, terms, action_sq, steps, source = borrowed(work)
    (rows, q0, goal0, centers0, velocities0, radii0, counts, action, goal, radii, active, keepout, lengths, t, w,
     low, high, old_pos, old_joints, old_floats, old_ints, old_moved, old_bools, pos, joints, floats, ints, points,
     lclr, moved, bools, obs) = borrowed((rows, q0, goal0, centers0, velocities0, radii0, counts, action, goal, radii,
                                         active, keepout, lengths, t, w, low, high, old_pos, old_joints, old_floats,
                                         old_ints, old_moved, old_bools, pos, joints, floats, ints, points, lclr,
                                         moved, bools, obs))
    index = rows if load else steps
    if not load:
        for e in range(rows.shape[0]):
            source[rows[e]] = e  # the instance a row starts instead of stepping
    q = old_joints[J_Q]
    prev_jv = old_joints[J_JOINT_VELOCITY]
    centers = old_moved[0]
    velocities = old_moved[1]
    new_q = joints[J_Q]
    new_c = moved[0]
    new_v = moved[1]
    for e in range(n_rows):
        i = rows[e] if load else e
        src = e if load else source[e]
        if src >= 0:
            start_row(i, src, n, k_obs, wrap, t, q0, goal0, centers0, velocities0, radii0, counts, new_q, goal, new_c,
                      new_v, radii, active, keepout)
        else:
            action_sq[e] = step_row(i, n, k_obs, mode, mjs, wrap, t, action, q, prev_jv, centers, velocities, radii,
                                    active, keepout, lengths, old_floats, joints, new_q, new_c, new_v, next_q,
                                    next_pos)
        # The new state's joint positions and goal distance.
        joint_positions_at(new_q, i, lengths, pos)
        gx = pos[i, n, 0] - goal[i, 0]
        gy = pos[i, n, 1] - goal[i, 1]
        floats[F_GOAL_DISTANCE, i] = math.sqrt(gx * gx + gy * gy)
    # The controller and the clearances of the new state.
    controller_rows(index, pos, goal, new_c, radii, new_v, has_vel, active, p, joints[J_JOINT_VELOCITY],
                    floats[F_LAMBDA], ints[I_CRITICAL_OBSTACLE], ints[I_CRITICAL_LINK], points[0], points[1], lclr)
    for e in range(n_rows):
        i = index[e]
        distance = floats[F_GOAL_DISTANCE, i]
        hit, low_all = row_clearance(i, n, k_obs, report_rule, t, pos, new_c, radii, active, lclr, link_low)
        got = distance < t[T_TOLERANCE]
        floats[F_MIN_CLEARANCE, i] = low_all
        if load or source[i] >= 0:
            start_episode_row(i, n, load, hit, low_all, joints, floats, ints, bools, terms)
        else:
            step_episode_row(i, n, distance, got, hit, low_all, action_sq[e], t, w, link_low, pos, old_pos,
                             old_joints, old_floats, old_ints, old_bools, joints, floats, ints, bools, terms)
    observe_rows(index, new_q, pos, goal, new_c, new_v, radii, active, lclr, joints[J_JOINT_VELOCITY],
                 joints[J_COMMAND], t, lengths, low, high, obs)
    keep_alive(work)


@_jit
def look_ahead_batch(q, jv, centers, velocities, radii, active, lengths, max_joint_speed, out):  # pragma: no cover
    """:func:`look_ahead_clearance` over a batch into ``out (N,)``."""
    qn = np.empty(q.shape[1])
    pos = np.empty((q.shape[1] + 1, 2))
    for i in range(q.shape[0]):
        out[i] = look_ahead_clearance(q, jv, centers, velocities, radii, active, i, lengths, max_joint_speed, qn, pos)


@_jit
def link_features_batch(q, pos, centers, velocities, radii, active, lengths, command, max_joint_speed, clip_value,
                        out):  # pragma: no cover - compiled
    """:func:`link_features_row` over a batch into ``out (N, n, n + 2)``."""
    n = q.shape[1]
    s_all = np.empty((n, centers.shape[1]))
    lclr = np.empty((n, centers.shape[1]))
    next_pos = np.empty((n + 1, 2))
    for i in range(q.shape[0]):
        link_features_row(q[i], pos[i], centers[i], velocities[i], radii[i], active[i], lengths, command[i],
                          max_joint_speed, clip_value, s_all, lclr, next_pos, out[i])
