"""Test-time filtering of a route chooser: check the network's best options by rollout, hold one that works.

Neural MP's test-time filtering (Dalal et al., 2024), over :mod:`agents.policies.route_choice`'s options: at an
episode's first step, the network's options are checked in its rank order, one *committed rollout* each, up to
:attr:`~agents.policies.route_choice.ViaPoints.filter_top_k` of them; the first that reaches the goal without a
collision is held for the rest of the episode, driven by the env's controller. A rollout runs in a batched copy of
the level loaded with the state rebuilt from the observation (:func:`start_arrays`), and its command at every step
is the deployed one (the controller's command to the held option,
:func:`~redundant_avoid_env.route_geometry.route_command_batch`, on the rollout's state). So on a level whose
obstacles do not move (level 1) the check is the episode to come, up to float32 rounding (of the observation the
start is rebuilt from, and that the deployed command reads). When none of the checked options works,
:attr:`~agents.policies.route_choice.ViaPoints.filter_fallback` acts: the memoryless network composition
(``"network"``) or a zero command (``"stop"``: the arm holds still).

What is in the loop at run time: the network (it ranks the options), the env's controller (it executes, and it
drives the checking rollouts) and a simulation of the level; no planner and no shield. The check assumes that the
obstacles move as the observation says (constant velocity, the env's own bounces): on a level whose obstacles turn
unpredictably it is no longer the episode to come. Even with moving obstacles that follow it (level 3), the check
held routes that then collided (5 of 378 in a validation sample; none when started from the env's true state, so
the float32 observation's rounding of the start is the cause), so it is exact only where nothing moves.

The policy is stateful: the harness calls :meth:`FilteredRouteChoicePolicy.episode_start` with the rows that start
an episode (:func:`agents.policies.registry.resolve_policy` keeps the hook); a row it has not seen is checked at its
first call too. A caller that never calls the hook is served as well: as the planner policy does, a row whose
joints are not where its last action took them (by more than :data:`JUMP_TOLERANCE` rad), or whose goal moved, is
taken to start an episode and checked again (the same observation asked twice is not a new episode).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.policies.route_choice import RouteChoicePolicy, ViaPoints
from redundant_avoid_env import route_geometry
from redundant_avoid_env.config import config_of
from redundant_avoid_env.levels import MAX_EPISODE_STEPS
from redundant_avoid_env.validation import integer_in_range

__all__ = ["FALLBACK", "JUMP_TOLERANCE", "UNCHECKED", "FilteredRouteChoicePolicy", "start_arrays"]

#: ``FilteredRouteChoicePolicy.held`` of a row not yet checked, and of a row where no checked option works.
UNCHECKED, FALLBACK = -1, -2
#: A row whose joints are this far (rad) from where its last action took them starts an episode. The observation
#: carries the joints as float32 cosines and sines (~1e-7 rad); a new episode's start is anywhere.
JUMP_TOLERANCE = 1e-4


def start_arrays(layout: Any, observation: NDArray[np.floating], geometry: tuple[Any, ...]
                 ) -> tuple[NDArray[Any], ...]:
    """``(q0, goal, centers, velocities, radii, counts)`` that start a task's rows in the state the observation shows
    (:meth:`~redundant_avoid_env.task.BatchedTask.load_arrays`'s arrays: its joint angles, goal and obstacles in
    world units, the active slots first); ``geometry`` is :func:`~agents.policies.route_choice.goal_frame_inputs`
    of the same rows."""
    obs = np.asarray(observation, dtype=np.float64)
    q0 = np.arctan2(obs[:, layout.slices["sin_q"]], obs[:, layout.slices["cos_q"]])
    _, _, goal, _, centers, velocities, radii, active = geometry
    order = np.argsort(~active, axis=1, kind="stable")  # the active slots first, in their order
    take = np.take_along_axis
    return (q0, np.ascontiguousarray(goal), take(centers, order[:, :, None], 1), take(velocities, order[:, :, None], 1),
            take(np.where(active, radii, 0.0), order, 1), active.sum(axis=1).astype(np.int64))


class FilteredRouteChoicePolicy:
    """The route-choice composition with test-time filtering (the module docstring).

    Args:
        env: the env (or its config) it acts in: ``joint_velocity`` mode (the controller executes).
        scores: the route chooser (observations' inputs ``(N, F)`` -> ``(N, K)`` scores).
        settings: the options and the filter (``filter_top_k >= 1``).
        max_episode_steps: the episode limit the checks count against (default: ``env``'s, else the levels').

    Attributes:
        held: per row, the option it holds, :data:`UNCHECKED` or :data:`FALLBACK`.
        checks: episode starts checked so far; ``rollouts``: the checking rollouts they ran.
    """

    def __init__(self, env: Any, scores: Callable[[NDArray[np.float32]], NDArray[np.float32]], settings: ViaPoints,
                 max_episode_steps: int | None = None) -> None:
        if not settings.filter_top_k:
            raise ValueError("test-time filtering needs settings.filter_top_k >= 1 (0 is the memoryless "
                             "RouteChoicePolicy)")
        config = config_of(env)
        if config.action_mode != "joint_velocity":
            # Under the shield the command that acts is not the one the check rolled out.
            raise ValueError(f"test-time filtering acts in action_mode 'joint_velocity' (the controller executes "
                             f"the held option), got {config.action_mode!r}")
        if max_episode_steps is None:
            max_episode_steps = getattr(env, "max_episode_steps", None) or MAX_EPISODE_STEPS
        self.max_episode_steps = integer_in_range("max_episode_steps", max_episode_steps, 1)
        self.network = RouteChoicePolicy(config, scores, settings)
        self.settings, self.config = settings, config
        self.n_joints = int(config.arm.n_joints)
        self.held = np.zeros(0, dtype=np.int64)
        self.elapsed = np.zeros(0, dtype=np.int64)
        self._expected_q = np.zeros((0, self.n_joints))  # where each row's last action takes its joints
        self._last_q = np.zeros((0, self.n_joints))  # each row's joints, as last observed
        self._goal = np.zeros((0, 2))  # each row's goal, as observed
        slices = self.network.layout.slices
        self._cos0, self._sin0, self._goal0 = (int(slices[k].start) for k in ("cos_q", "sin_q", "goal"))
        self.checks = 0
        self.rollouts = 0
        self._tasks: dict[int, Any] = {}

    def episode_start(self, mask: NDArray[np.bool_]) -> None:
        """Rows of ``mask`` start an episode: they are checked again at their next call."""
        mask = np.asarray(mask, dtype=bool).reshape(-1)
        if mask.shape != self.held.shape:
            self._resize(mask.size)
        self.held[mask] = UNCHECKED
        self.elapsed[mask] = 0

    def __call__(self, observation: NDArray[np.floating]) -> NDArray[np.float32]:
        batch, single = self.network.batch(observation)
        if batch.shape[0] != self.held.shape[0]:
            self._resize(batch.shape[0])
        # An episode the hook was not told about (one compiled pass; the same observation asked again is not one).
        q, started = np.empty((batch.shape[0], self.n_joints)), np.empty(batch.shape[0], dtype=bool)
        route_geometry.episode_starts(np.ascontiguousarray(batch), self._cos0, self._sin0, self._goal0,
                                      self._expected_q, self._last_q, self._goal, JUMP_TOLERANCE, q, started)
        self.held[started] = UNCHECKED
        self.elapsed[started] = 0
        fresh = self.held == UNCHECKED
        if fresh.any():
            rows = np.flatnonzero(fresh)
            self.held[rows] = self.check(batch[rows], self.max_episode_steps - self.elapsed[rows])
        holding = self.held >= 0
        if holding.all():  # the usual step: every row holds its option
            action = self.network.command(batch, self.held)
        else:
            action = np.zeros((batch.shape[0], self.n_joints), dtype=np.float32)
            if holding.any():
                action[holding] = self.network.command(batch[holding], self.held[holding])
            lost = self.held == FALLBACK
            if lost.any() and self.settings.filter_fallback == "network":
                action[lost] = self.network(batch[lost])
        self.elapsed += 1
        # The env's joint_velocity step: q + max_joint_speed * clip(action, -1, 1) (compared modulo 2π).
        self._expected_q = q + self.network.max_joint_speed * np.clip(action, -1.0, 1.0)
        self._last_q = q
        self._goal = batch[:, self._goal0:self._goal0 + 2].astype(np.float64)
        return action[0] if single else action

    def check(self, observations: NDArray[np.float32], budget: NDArray[np.int64]) -> NDArray[np.int64]:
        """Per row, the first of the network's top ``filter_top_k`` options (in its rank order) whose committed
        rollout, with ``budget`` steps left, reaches the goal without a collision; else :data:`FALLBACK`."""
        network = self.network
        geometry = network.geometry(observations)  # one pass: the chooser's inputs and the rebuilt states
        scores = network.option_scores(observations, geometry[0])
        ranks = np.argsort(-scores, axis=1, kind="stable")[:, :self.settings.filter_top_k]  # ties: lower first
        starts = start_arrays(network.layout, observations, geometry)
        held = np.full(observations.shape[0], FALLBACK, dtype=np.int64)
        self.checks += observations.shape[0]
        todo = np.flatnonzero(budget > 0)
        for rank in range(ranks.shape[1]):
            if todo.size == 0:
                break
            works = self.works(tuple(a[todo] for a in starts), ranks[todo, rank], budget[todo])
            held[todo[works]] = ranks[todo[works], rank]
            todo = todo[~works]
        return held

    def works(self, starts: tuple[NDArray[Any], ...], choice: NDArray[np.int64],
              budget: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Per row, whether holding option ``choice`` from the state ``starts`` (:func:`start_arrays`) reaches the
        goal without a collision within ``budget`` steps: one rollout per row, all rows in one task stepped by one
        compiled call (:func:`~redundant_avoid_env.route_geometry.route_rollouts`)."""
        m = int(choice.shape[0])
        task = self._tasks.get(m)
        if task is None:  # one task per batch size, reused: a load costs a compiled pass, a new task far more
            task = self._tasks[m] = self.config.make_task(m)
        task.load_arrays(np.arange(m), *starts)
        network = self.network
        ok = route_geometry.route_rollouts(task, choice, budget, network.margins, network.directions,
                                           self.settings.switch_radius, network.controller.params,
                                           network.max_joint_speed)
        self.rollouts += m
        return ok

    def _resize(self, n: int) -> None:
        self.held = np.full(n, UNCHECKED, dtype=np.int64)
        self.elapsed = np.zeros(n, dtype=np.int64)
        self._expected_q = np.full((n, self.n_joints), np.nan)  # never close: every row starts unchecked anyway
        self._last_q = np.full((n, self.n_joints), np.nan)
        self._goal = np.full((n, 2), np.nan)
