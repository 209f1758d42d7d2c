"""The route-choosing policy's geometry over batch rows (``agents.policies.route_choice``), compiled: the chooser's
goal-frame inputs, the chosen option's via-point and the controller's command towards it. (Outside the kernels'
package, as the shield's kernels are: its cache entries' stamp covers the kernels it inlines, and an edit here leaves
theirs valid.)

Two entry points, one per side of the chooser's network: :func:`route_inputs_batch` (observation -> goal-frame
features, joint positions and obstacle slots) and :func:`route_command_batch` (chosen option -> target -> the
controller, :func:`~redundant_avoid_env.kernels.controller_batch`, -> normalized command). They repeat the numpy
path's arithmetic operation by operation, in its order, so that every number is the same to the bit (the numpy twin:
``tests/oracle/route_choice.py``); the transcendental functions (``arctan2``, ``cos``, ``sin``) stay with numpy,
whose implementations differ from numba's in the last bit on some CPUs, and reach the kernel as arrays.

And the test-time filter's two (``agents.policies.route_filter``): :func:`route_rollouts`, its check, and
:func:`episode_starts`, which finds the episodes a caller did not announce (it compares with a tolerance, so
numba's ``atan2`` serves).
"""

from __future__ import annotations

import math

import numpy as np

from .kernels import (
    ACTION_JOINT_VELOCITY,
    B_COLLIDED,
    C_CHECKED,
    J_JOINT_VELOCITY,
    J_Q,
    T_ACTION_MODE,
    T_COLLISION_RULE,
    T_MAX_JOINT_SPEED,
    T_TERMINATE,
    T_TOLERANCE,
    T_WRAP,
    controller_batch,
    controller_batch_in,
    controller_workspace,
    joint_positions_at,
    segment_clearances_at,
)
from .kernels._compile import _jit, _row, borrowed, keep_alive  # compile options (inlined rows, numpy errors)
from .kernels.task import row_clearance, step_row

# Indices of ``route_inputs_batch``'s ``index`` argument: where the observation's blocks start, and ``K``.
R_END_EFFECTOR, R_GOAL, R_OBSTACLES, R_CLEARANCE, R_N_OBSTACLES = 0, 1, 2, 3, 4
# The fields of one obstacle slot of the observation (``observation.OBSTACLE_FIELDS``).
_OFFSET, _VELOCITY, _RADIUS, _PRESENT, _SLOT = 0, 2, 4, 5, 6


@_row
def goal_frame_row(obs, cos_a, sin_a, cos_g, sin_g, index, reach, lengths, i,
                   features, pos, goal, ee, centers, vel, radii, active):  # pragma: no cover - compiled
    """Row ``i``: joint positions (``cumsum`` of the link steps, base at the origin), the obstacle slots in world
    units (inactive: zeros) and the goal-frame features (``goal_frame_features``: goal distance, joint points,
    link directions, obstacle slots, link clearances; float32)."""
    n = lengths.shape[0]
    k_obs = radii.shape[1]
    e0, g0, o0, c0 = index[R_END_EFFECTOR], index[R_GOAL], index[R_OBSTACLES], index[R_CLEARANCE]
    ee[i, 0] = obs[i, e0] * reach
    ee[i, 1] = obs[i, e0 + 1] * reach
    gx = obs[i, g0] * reach
    gy = obs[i, g0 + 1] * reach
    goal[i, 0] = gx
    goal[i, 1] = gy
    c = cos_g[i]
    s = sin_g[i]
    pos[i, 0, 0] = 0.0
    pos[i, 0, 1] = 0.0
    pos[i, 1, 0] = cos_a[i, 0] * lengths[0]  # numpy's cumsum starts at the first step (not 0 + it: -0.0 stays)
    pos[i, 1, 1] = sin_a[i, 0] * lengths[0]
    for j in range(1, n):
        pos[i, j + 1, 0] = pos[i, j, 0] + cos_a[i, j] * lengths[j]
        pos[i, j + 1, 1] = pos[i, j, 1] + sin_a[i, j] * lengths[j]
    features[i, 0] = np.float32(np.sqrt(gx * gx + gy * gy) / reach)
    last_x = 0.0
    last_y = 0.0
    for j in range(n):
        x = pos[i, j + 1, 0]
        y = pos[i, j + 1, 1]
        px = (c * x + s * y) / reach
        py = (c * y - s * x) / reach
        features[i, 1 + 2 * j] = np.float32(px)
        features[i, 2 + 2 * j] = np.float32(py)
        lx = px - last_x
        ly = py - last_y
        norm = max(np.sqrt(lx * lx + ly * ly), 1e-9)
        features[i, 1 + 2 * n + 2 * j] = np.float32(lx / norm)
        features[i, 2 + 2 * n + 2 * j] = np.float32(ly / norm)
        last_x = px
        last_y = py
    base = 1 + 4 * n
    for k in range(k_obs):
        slot = o0 + _SLOT * k
        on = obs[i, slot + _PRESENT] > 0.5
        present = 1.0 if on else 0.0
        active[i, k] = on
        if on:
            cx = obs[i, slot + _OFFSET] * reach + ee[i, 0]
            cy = obs[i, slot + _OFFSET + 1] * reach + ee[i, 1]
            vx = obs[i, slot + _VELOCITY]
            vy = obs[i, slot + _VELOCITY + 1]
            r = obs[i, slot + _RADIUS]
        else:
            cx = 0.0
            cy = 0.0
            vx = 0.0
            vy = 0.0
            r = 0.0
        centers[i, k, 0] = cx
        centers[i, k, 1] = cy
        vel[i, k, 0] = vx
        vel[i, k, 1] = vy
        radii[i, k] = r
        f = base + 6 * k
        features[i, f] = np.float32((c * cx + s * cy) / reach * present)
        features[i, f + 1] = np.float32((c * cy - s * cx) / reach * present)
        features[i, f + 2] = np.float32((c * vx + s * vy) * present)
        features[i, f + 3] = np.float32((c * vy - s * vx) * present)
        features[i, f + 4] = np.float32(r)
        features[i, f + 5] = np.float32(present)
    base += 6 * k_obs
    for j in range(n):
        features[i, base + j] = np.float32(obs[i, c0 + j])


@_jit
def route_inputs_batch(obs, cos_a, sin_a, cos_g, sin_g, index, reach, lengths):  # pragma: no cover - compiled
    """:func:`goal_frame_row` over a batch: ``obs (N, D)`` float64, ``cos_a/sin_a (N, n)`` of the link angles,
    ``cos_g/sin_g (N,)`` of the goal's bearing, ``index`` the blocks' starts and ``K`` (``R_*``) -> ``(features (N, F)
    float32, positions (N, n + 1, 2), goal (N, 2), end-effector (N, 2), centers (N, K, 2), velocities (N, K, 2),
    radii (N, K), active (N, K))``."""
    n_batch = obs.shape[0]
    n = lengths.shape[0]
    k_obs = index[R_N_OBSTACLES]
    features = np.empty((n_batch, 1 + 5 * n + 6 * k_obs), dtype=np.float32)
    pos = np.empty((n_batch, n + 1, 2))
    goal = np.empty((n_batch, 2))
    ee = np.empty((n_batch, 2))
    centers = np.empty((n_batch, k_obs, 2))
    vel = np.empty((n_batch, k_obs, 2))
    radii = np.empty((n_batch, k_obs))
    active = np.empty((n_batch, k_obs), dtype=np.bool_)
    for i in range(n_batch):
        goal_frame_row(obs, cos_a, sin_a, cos_g, sin_g, index, reach, lengths, i, features, pos, goal, ee, centers,
                       vel, radii, active)
    return features, pos, goal, ee, centers, vel, radii, active


@_row
def route_target_row(goal, ee, centers, radii, active, choice, margins, directions, switch_radius, i,
                     target):  # pragma: no cover - compiled
    """Row ``i``'s target: option ``choice``'s via-point beside the blocking obstacle (the active one nearest the
    end-effector–goal segment net of its radius; options ``1..AM`` left, ``AM+1..2AM`` right, option
    ``1 + side A M + a M + j`` at ``directions[a]`` (``cos θ, sin θ`` from the obstacle→goal direction) and
    ``margins[j]``), or the goal (option 0, no active obstacle, or the via-point passed: within ``switch_radius`` of
    it or nearer the goal than it)."""
    gx = goal[i, 0]
    gy = goal[i, 1]
    ex = ee[i, 0]
    ey = ee[i, 1]
    target[i, 0] = gx
    target[i, 1] = gy
    option = choice[i]
    m = margins.shape[0]
    per_side = directions.shape[0] * m
    blocking = -1
    best = np.inf
    if option > 0:
        s0 = gx - ex
        s1 = gy - ey
        length_sq = max(s0 * s0 + s1 * s1, 1e-12)
        for k in range(radii.shape[1]):
            if not active[i, k]:
                continue
            cx = centers[i, k, 0]
            cy = centers[i, k, 1]
            t = min(max(((cx - ex) * s0 + (cy - ey) * s1) / length_sq, 0.0), 1.0)
            dx = (ex + t * s0) - cx
            dy = (ey + t * s1) - cy
            gap = np.sqrt(dx * dx + dy * dy) - radii[i, k]
            if blocking < 0 or gap < best or (np.isnan(gap) and not np.isnan(best)):  # argmin: first min / NaN
                blocking = k
                best = gap
    if blocking >= 0:
        cx = centers[i, blocking, 0]
        cy = centers[i, blocking, 1]
        ux = gx - cx
        uy = gy - cy
        norm = max(np.sqrt(ux * ux + uy * uy), 1e-9)
        ux /= norm
        uy /= norm
        nx = -uy
        ny = ux
        side = (option - 1) // per_side  # 0: left (+), 1: right (-)
        within = (option - 1) % per_side
        reach = radii[i, blocking] + margins[within % m]
        cos_a = directions[within // m, 0]
        sin_a = directions[within // m, 1]
        if side == 1:
            sin_a = -sin_a
        vx = cx + reach * (cos_a * ux + sin_a * nx)  # 90° (0, 1): cx + reach * (±nx), as numpy's vias
        vy = cy + reach * (cos_a * uy + sin_a * ny)
        dx = ex - vx
        dy = ey - vy
        near = np.sqrt(dx * dx + dy * dy) < switch_radius
        dx = ex - gx
        dy = ey - gy
        wx = vx - gx
        wy = vy - gy
        if not (near or np.sqrt(dx * dx + dy * dy) <= np.sqrt(wx * wx + wy * wy)):
            target[i, 0] = vx
            target[i, 1] = vy


@_jit
def route_command_batch(pos, goal, ee, centers, vel, radii, active, choice, margins, directions, switch_radius,
                        params, max_joint_speed):  # pragma: no cover - compiled
    """:func:`route_target_row` and the controller (:func:`~redundant_avoid_env.kernels.controller_batch`) over a
    batch (the outputs of :func:`route_inputs_batch`, ``choice (N,)`` in ``0..2AM``) -> ``(command (N, n) float32``
    (the joint velocity over ``max_joint_speed``, clipped to [-1, 1]), ``target (N, 2))``."""
    n_batch = pos.shape[0]
    n = pos.shape[1] - 1
    k_obs = radii.shape[1]
    target = np.empty((n_batch, 2))
    for i in range(n_batch):
        route_target_row(goal, ee, centers, radii, active, choice, margins, directions, switch_radius, i, target)
    jv = np.empty((n_batch, n))
    lam = np.empty(n_batch)
    cobs = np.empty(n_batch, dtype=np.int64)
    clink = np.empty(n_batch, dtype=np.int64)
    crit_pt = np.empty((n_batch, 2))
    crit_dir = np.empty((n_batch, 2))
    lclr = np.empty((n_batch, n, k_obs))
    # The controller's compiled entry point, not a copy of it inlined here; a run-time True, as its Python callers
    # pass (a literal would compile it a second time).
    controller_batch(pos, target, centers, radii, vel, n_batch >= 0, active, params, jv, lam, cobs, clink, crit_pt,
                     crit_dir, lclr)
    command = np.empty((n_batch, n), dtype=np.float32)
    for i in range(n_batch):
        for j in range(n):
            command[i, j] = np.float32(normalized_command(jv[i, j], max_joint_speed))
    return command, target


@_row
def normalized_command(joint_velocity, max_joint_speed):  # pragma: no cover - compiled
    """A joint velocity over ``max_joint_speed``, clipped to [-1, 1] as ``np.clip`` does (NaN passes through)."""
    v = joint_velocity / max_joint_speed
    if v < -1.0:
        v = -1.0
    elif v > 1.0:
        v = 1.0
    return v


@_jit
def episode_starts(obs, cos0, sin0, goal0, expected_q, last_q, last_goal, tolerance, q,
                   started):  # pragma: no cover - compiled
    """Per row of the observations ``obs (N, D)`` (joints as cosines at ``cos0..``, sines at ``sin0..``, the goal at
    ``goal0, goal0 + 1``): its joints into ``q (N, n)`` and, into ``started (N,)``, whether it starts an episode
    nobody announced: its goal differs from ``last_goal``, or its joints are more than ``tolerance`` rad (modulo
    2π) from ``expected_q`` (where its last action took them) and not exactly ``last_q`` (the same observation
    asked again). NaN in the records (a row never seen): a start."""
    n = q.shape[1]
    two_pi = 2.0 * math.pi
    for i in range(obs.shape[0]):
        jump = False
        same = True
        for j in range(n):
            qj = math.atan2(obs[i, sin0 + j], obs[i, cos0 + j])
            q[i, j] = qj
            gap = abs((qj - expected_q[i, j] + math.pi) % two_pi - math.pi)
            jump = jump or gap > tolerance
            same = same and qj == last_q[i, j]
        moved_goal = obs[i, goal0] != last_goal[i, 0] or obs[i, goal0 + 1] != last_goal[i, 1]
        started[i] = moved_goal or (jump and not same)


def route_rollouts(task: object, choice: np.ndarray, budget: np.ndarray, margins: np.ndarray,
                   directions: np.ndarray, switch_radius: float, params: np.ndarray,
                   max_joint_speed: float) -> np.ndarray:
    """``(N,) bool``: per row of ``task`` (a :class:`~redundant_avoid_env.task.BatchedTask` in ``joint_velocity``
    mode), whether the controller driving route option ``choice`` from the row's present state
    (:func:`route_command_batch` on the state) reaches the goal without a collision within ``budget`` steps, by the
    env's step rule. One compiled call for every step of every row; the task is left as it was.

    The step is the env's own row functions (``step_row``, ``joint_positions_at``, ``segment_clearances_at``,
    ``row_clearance``), without what the outcome does not read: the observation, the reward and the controller's
    command to the goal that :func:`~redundant_avoid_env.kernels.task_rows` also computes (the equality with the
    env's step is tested, ``tests/agents/policies/test_route_filter.py``)."""
    scene, settings, present = task.kernel_state()  # type: ignore[attr-defined]
    n_rows = scene.goal.shape[0]
    choice = np.ascontiguousarray(choice, dtype=np.int64)
    budget = np.ascontiguousarray(budget, dtype=np.int64)
    n_options = 1 + 2 * int(np.shape(directions)[0]) * int(np.shape(margins)[0])
    if choice.shape != (n_rows,) or budget.shape != (n_rows,) or (choice < 0).any() or (choice >= n_options).any():
        # (An option out of range would index past the compiled loop's arrays.)
        raise ValueError(f"choice and budget must be ({n_rows},) arrays, choice in 0..{n_options - 1}, got shapes "
                         f"{choice.shape}, {budget.shape}")
    if settings.task[T_ACTION_MODE] != ACTION_JOINT_VELOCITY:
        # The rollout's action is the controller's normalized command: a joint-velocity action.
        raise ValueError("route_rollouts steps a task in action_mode 'joint_velocity'")
    return _route_rollout_batch(
        choice, budget,
        np.ascontiguousarray(margins, dtype=np.float64), np.ascontiguousarray(directions, dtype=np.float64),
        float(switch_radius), params, float(max_joint_speed), *scene, settings.lengths, settings.task,
        present.positions, present.joints, present.floats, present.moved, present.bools)


@_jit
def _route_rollout_batch(choice, budget, margins, directions, switch_radius, params, max_joint_speed,
                         goal, radii, active, keepout, lengths, t, pos, joints, floats, moved,
                         bools):  # pragma: no cover
    """:func:`route_rollouts`' loop, stepping the state packs (copies) in place: the command to the option, then per
    row the env's step, clearance and flags, as :func:`~redundant_avoid_env.kernels.task_rows` computes them."""
    n_batch = goal.shape[0]
    n = pos.shape[1] - 1
    k_obs = radii.shape[1]
    mode = t[T_ACTION_MODE]
    mjs = t[T_MAX_JOINT_SPEED]
    wrap = t[T_WRAP] != 0.0
    report_rule = t[T_COLLISION_RULE] != 0.0
    terminate = t[T_TERMINATE] != 0.0
    ok = np.zeros(n_batch, dtype=np.bool_)
    done = np.zeros(n_batch, dtype=np.bool_)
    collided = np.zeros(n_batch, dtype=np.bool_)
    longest = 0
    for i in range(n_batch):
        done[i] = budget[i] <= 0
        collided[i] = bools[B_COLLIDED, i]  # a start in collision counts, as in the env
        longest = max(longest, budget[i])
    # route_command_batch's work and the step's, their buffers allocated once for the whole rollout.
    ee, target, action = np.empty((n_batch, 2)), np.empty((n_batch, 2)), np.empty((n_batch, n))
    jv, lam = np.empty((n_batch, n)), np.empty(n_batch)
    cobs, clink = np.empty(n_batch, dtype=np.int64), np.empty(n_batch, dtype=np.int64)
    crit_pt, crit_dir, clr = np.empty((n_batch, 2)), np.empty((n_batch, 2)), np.empty((n_batch, n, k_obs))
    s_all, link_low, next_q, next_pos = np.empty((n, k_obs)), np.empty(n), np.empty(n), np.empty((n + 1, 2))
    work, rows = controller_workspace(n, k_obs, params[C_CHECKED] == 2.0), np.arange(n_batch)
    # The controller is called through its compiled entry point (the one controller_batch calls, so that its row
    # loop is not compiled again here), with a run-time boolean as its Python callers give it (a literal would
    # compile a second specialization: about a minute more of the set-up's warm-up) and its buffers bound once;
    # every array as a borrowed view (no reference counts).
    has_vel = n_batch >= 0  # a run-time True
    (b_pos, b_target, b_centers, b_radii, b_vel, b_active, b_params, b_jv, b_lam, b_cobs, b_clink, b_crit_pt,
     b_crit_dir, b_clr, b_goal, b_ee, b_choice, b_margins, b_directions, b_action, b_keepout, b_lengths, b_t,
     b_joints, b_floats, b_s_all, b_link_low, b_next_q, b_next_pos) = borrowed(
        (pos, target, moved[0], radii, moved[1], active, params, jv, lam, cobs, clink, crit_pt, crit_dir, clr, goal,
         ee, choice, margins, directions, action, keepout, lengths, t, joints, floats, s_all, link_low, next_q,
         next_pos))
    q = b_joints[J_Q]
    prev_jv = b_joints[J_JOINT_VELOCITY]
    for step in range(1, longest + 1):
        for i in range(n_batch):
            b_ee[i, 0] = b_pos[i, n, 0]
            b_ee[i, 1] = b_pos[i, n, 1]
            route_target_row(b_goal, b_ee, b_centers, b_radii, b_active, b_choice, b_margins, b_directions,
                             switch_radius, i, b_target)
        controller_batch_in(work, rows, b_pos, b_target, b_centers, b_radii, b_vel, has_vel, b_active, b_params,
                            b_jv, b_lam, b_cobs, b_clink, b_crit_pt, b_crit_dir, b_clr)
        finished = True
        for i in range(n_batch):
            if not done[i]:
                for j in range(n):  # as route_command_batch: the float32 the deployed command is
                    b_action[i, j] = np.float64(np.float32(normalized_command(b_jv[i, j], max_joint_speed)))
                # The env's step of the row (in place: each row function reads an entry before it writes it).
                step_row(i, n, k_obs, mode, mjs, wrap, b_t, b_action, q, prev_jv, b_centers, b_vel, b_radii,
                         b_active, b_keepout, b_lengths, b_floats, b_joints, q, b_centers, b_vel, b_next_q,
                         b_next_pos)
                joint_positions_at(q, i, b_lengths, b_pos)
                gx = b_pos[i, n, 0] - b_goal[i, 0]
                gy = b_pos[i, n, 1] - b_goal[i, 1]
                segment_clearances_at(b_pos, b_centers, b_radii, b_active, i, b_s_all, b_clr)
                hit, _ = row_clearance(i, n, k_obs, report_rule, b_t, b_pos, b_centers, b_radii, b_active, b_clr,
                                       b_link_low)
                got = math.sqrt(gx * gx + gy * gy) < b_t[T_TOLERANCE]
                collided[i] = collided[i] or hit
                ok[i] = got and not collided[i]
                done[i] = got or (terminate and hit) or step >= budget[i]
            finished = finished and done[i]
        if finished:
            break
    keep_alive((pos, target, moved, radii, active, params, jv, lam, cobs, clink, crit_pt, crit_dir, clr, goal, ee,
                choice, margins, directions, action, keepout, lengths, t, joints, floats, s_all, link_low, next_q,
                next_pos, work, rows))  # the borrowed views' owners, until here
    return ok
