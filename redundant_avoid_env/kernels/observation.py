"""The observation of batch rows, with the optional link features and obstacle sides."""

from __future__ import annotations

import math

import numpy as np

from ._compile import _row
from .geometry import (
    closest_fraction,
    joint_jacobian_column,
    joint_positions,
    link_gap,
    link_point_gap,
    segment_clearances,
    wrap_angle,
)
from .settings import (
    ACTION_RESIDUAL,
    T_ACTION_MODE,
    T_CLEARANCE_CLIP,
    T_LINK_FEATURES,
    T_LOOK_AHEAD_APPLIED,
    T_MAX_JOINT_SPEED,
    T_REACH,
    T_SIDE_FEATURES,
)


@_row
def link_features_row(q, pos, centers, velocities, radii, active, lengths, command, max_joint_speed, clip_value,
                      s_all, lclr, next_pos, out):  # pragma: no cover - compiled
    """For each link ``i`` and its nearest active obstacle, ``out (n, n + 2)``: ``∂d_i/∂c_j`` (``max_joint_speed ·
    n̂ᵀ J_p``), the clearance's rate from the obstacle's motion (``−n̂ · v``), and the clearance one step ahead
    under the normalized ``command`` (obstacle moving on); zeros and ``clip_value`` beyond
    ``clip_value``."""
    n = q.shape[0]
    k_obs = centers.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
        out[i, n] = 0.0
        out[i, n + 1] = clip_value
    if k_obs > 0:  # one exit, as in combine
        segment_clearances(pos, centers, radii, active, s_all, lclr)
        qn = np.empty(n)
        for j in range(n):
            qn[j] = q[j] + max_joint_speed * command[j]
        joint_positions(qn, lengths, next_pos)
        for link in range(n):
            k = 0
            for kk in range(1, k_obs):
                if lclr[link, kk] < lclr[link, k]:
                    k = kk
            clearance = lclr[link, k]
            if not clearance < clip_value:
                continue
            _, px, py, nx, ny = link_point_gap(pos[link, 0], pos[link, 1], pos[link + 1, 0], pos[link + 1, 1],
                                               s_all[link, k], centers[k, 0], centers[k, 1], radii[k])
            for j in range(link + 1):
                jx, jy = joint_jacobian_column(px, py, pos[j, 0], pos[j, 1])
                out[link, j] = (nx * jx + ny * jy) * max_joint_speed
            out[link, n] = -(nx * velocities[k, 0] + ny * velocities[k, 1])
            ahead = link_gap(next_pos, link, centers[k, 0] + velocities[k, 0], centers[k, 1] + velocities[k, 1],
                             radii[k])
            out[link, n + 1] = min(ahead if active[k] else np.inf, clip_value)


@_row
def obstacle_sides_row(pos, goal, centers, active, reach, out):  # pragma: no cover - compiled
    """Which way round each obstacle, into ``out (1 + 3 K,)``: first the goal's bearing about the base relative to
    the end-effector's (``wrap(θ_goal − θ_ee) / π``: > 0 means turning counter-clockwise is the shorter way), then
    per slot the obstacle's bearing ``wrap(θ_c − θ_ee) / π``, its signed offset from the base–goal line
    (``ĝ × (c − base) / R``: > 0 left of the line), and its signed offset from the arm's nearest link
    (``û × (c − p) / R``, ``û`` the link's direction, ``p`` the link's point nearest the centre: > 0 on the
    link's left); zeros for an empty slot. Bearings are angles about the base (``pos[0]``)."""
    n = pos.shape[0] - 1
    k_obs = centers.shape[0]
    bx = pos[0, 0]
    by = pos[0, 1]
    theta_e = math.atan2(pos[n, 1] - by, pos[n, 0] - bx)
    gx = goal[0] - bx
    gy = goal[1] - by
    out[0] = wrap_angle(math.atan2(gy, gx) - theta_e) / math.pi
    gnorm = math.sqrt(gx * gx + gy * gy)
    ux = gx / gnorm if gnorm > 1e-9 else 1.0
    uy = gy / gnorm if gnorm > 1e-9 else 0.0
    for k in range(k_obs):
        o = 1 + 3 * k
        out[o] = 0.0
        out[o + 1] = 0.0
        out[o + 2] = 0.0
        if active[k]:
            cx = centers[k, 0] - bx
            cy = centers[k, 1] - by
            out[o] = wrap_angle(math.atan2(cy, cx) - theta_e) / math.pi
            out[o + 1] = (ux * cy - uy * cx) / reach
            best = np.inf
            side = 0.0
            for link in range(n):
                ax = pos[link, 0]
                ay = pos[link, 1]
                dx = pos[link + 1, 0] - ax
                dy = pos[link + 1, 1] - ay
                length_sq = dx * dx + dy * dy
                s = closest_fraction(ax, ay, pos[link + 1, 0], pos[link + 1, 1], centers[k, 0], centers[k, 1])
                # radius 0: the link nearest the centre
                gap, px, py, _, _ = link_point_gap(ax, ay, pos[link + 1, 0], pos[link + 1, 1], s, centers[k, 0],
                                                   centers[k, 1], 0.0)
                wx = centers[k, 0] - px
                wy = centers[k, 1] - py
                if gap < best:
                    best = gap
                    side = (dx * wy - dy * wx) / max(math.sqrt(length_sq), 1e-9) / reach
            out[o + 2] = side


@_row
def observe_rows(rows, q, pos, goal, centers, velocities, radii, active, lclr, jv, applied, t, lengths, low, high,
                 out):  # pragma: no cover - compiled
    """The observation of the batch rows ``rows`` into ``out (N, D)`` float32, clipped into ``[low, high]`` in
    float64 (layout: the env's docstring): joints' cos/sin, end-effector, goal and their offset over the reach;
    per obstacle slot its offset, velocity, radius, activity; per link its clearance (clipped); residual mode: the
    controller's command; with link features: :func:`link_features_row`, its look-ahead under the controller's
    command ``jv`` or, with ``T_LOOK_AHEAD_APPLIED``, under the normalized command ``applied`` of the last step;
    with obstacle side features: :func:`obstacle_sides_row`. (The row loop lives here, as in
    :func:`controller_rows`.)"""
    n = q.shape[1]
    k_obs = centers.shape[1]
    reach = t[T_REACH]
    mjs = t[T_MAX_JOINT_SPEED]
    clip_value = t[T_CLEARANCE_CLIP]
    row = np.empty(low.shape[0])
    features = np.empty((n, n + 2))
    s_all = np.empty((n, k_obs))
    lclr2 = np.empty((n, k_obs))
    next_pos = np.empty((n + 1, 2))
    command = np.empty(n)
    sides = np.empty(1 + 3 * k_obs)
    for e in range(rows.shape[0]):
        i = rows[e]
        ex = pos[i, n, 0]
        ey = pos[i, n, 1]
        for j in range(n):
            row[j] = math.cos(q[i, j])
            row[n + j] = math.sin(q[i, j])
        o = 2 * n
        row[o] = ex / reach
        row[o + 1] = ey / reach
        row[o + 2] = goal[i, 0] / reach
        row[o + 3] = goal[i, 1] / reach
        row[o + 4] = (goal[i, 0] - ex) / reach
        row[o + 5] = (goal[i, 1] - ey) / reach
        o += 6
        for k in range(k_obs):
            if active[i, k]:
                row[o] = (centers[i, k, 0] - ex) / reach
                row[o + 1] = (centers[i, k, 1] - ey) / reach
                row[o + 2] = velocities[i, k, 0]
                row[o + 3] = velocities[i, k, 1]
                row[o + 4] = radii[i, k]
                row[o + 5] = 1.0
            else:
                for f in range(6):
                    row[o + f] = 0.0
            o += 6
        for j in range(n):
            low_j = np.inf
            for k in range(k_obs):
                if lclr[i, j, k] < low_j:
                    low_j = lclr[i, j, k]
            row[o + j] = min(low_j, clip_value)
        o += n
        if t[T_ACTION_MODE] == ACTION_RESIDUAL:
            for j in range(n):
                row[o + j] = min(max(jv[i, j] / mjs, -1.0), 1.0)
            o += n
        if t[T_LINK_FEATURES] != 0.0:
            applied_command = t[T_LOOK_AHEAD_APPLIED] != 0.0
            for j in range(n):
                c = applied[i, j] if applied_command else jv[i, j] / mjs
                command[j] = min(max(c, -1.0), 1.0)
            link_features_row(q[i], pos[i], centers[i], velocities[i], radii[i], active[i], lengths, command, mjs,
                              clip_value, s_all, lclr2, next_pos, features)
            for a in range(n):
                for f in range(n + 2):
                    row[o] = features[a, f]
                    o += 1
        if t[T_SIDE_FEATURES] != 0.0:
            obstacle_sides_row(pos[i], goal[i], centers[i], active[i], reach, sides)
            for f in range(sides.shape[0]):
                row[o + f] = sides[f]
            o += sides.shape[0]
        for f in range(out.shape[1]):
            out[i, f] = np.float32(min(max(row[f], low[f]), high[f]))
