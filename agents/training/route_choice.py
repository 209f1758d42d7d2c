"""Distil the choice of route into a network: option values labelled by rollouts, DAgger on the learner's states.

The composition is :mod:`agents.policies.route_choice`'s: a network scores the route options, the env's controller
drives the chosen one. The expert is a *search over routes*: from a state, the controller is rolled out once per
option, committed to it (to its via-point, then the goal), in a batched copy of the level pinned to that state
(the obstacles as they are, moving on as they move), with the episode's remaining steps. Each option's value is
``1 − T/T_max`` if it reaches the goal in ``T`` steps with no collision, else ``−1``
(:class:`RouteChoiceLabeler`). The label is a function of the state alone (no time index beyond the observation's,
no randomness), and one label costs ``K`` short controller rollouts, not a plan.

* :func:`collect_route_choices` steps a vector env of the level: the expert acts in round 0 (its best option at
  each episode's start, committed), the network in a DAgger round (``learner``; with probability ``beta`` per
  episode the expert instead), and every ``label_every``-th visited state of a row is labelled.
* :func:`fit_route_choice` regresses an MLP on the values (:func:`agents.training.route_distillation.fit_mlp`).
* :func:`failure_breakdown` says where a fitted chooser loses: the option set (no option works from the start),
  its first choice, or a later one.

``shield`` (a :class:`~agents.policies.shield.ShieldConfig`) makes the shield the executor, in the rollouts that
label and in the episodes that visit: every command, the expert's and the learner's, goes through
:func:`redundant_avoid_env.safety.shield_commands` as the deployed ``{"route_choice", "shield"}`` composition
applies it (the controller's goal command as its fallback candidate, the keep-out estimated from the present
state). The values are then those of the routes *the shield can drive*, which is what a shield-executed network
should choose by (on level 3 the controller alone cannot dodge the drifters).
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.policies.route_choice import ROUTE_CHOICE_ENV_KWARGS, RouteChoicePolicy, ViaPoints, passed
from agents.policies.shield import ShieldConfig, shield_state
from agents.training.labelled_data import LabelledArrays
from redundant_avoid_env.config import EnvConfig
from redundant_avoid_env.controller import NullSpaceController
from redundant_avoid_env.levels import LEVELS, MAX_EPISODE_STEPS
from redundant_avoid_env.safety import candidate_spread
from redundant_avoid_env.validation import integer_in_range

__all__ = ["FAILURE_KINDS", "ChoiceData", "RouteChoiceLabeler", "collect_route_choices", "command_shield",
           "diagnose_model", "failure_breakdown", "failure_kind", "filtered_route_choice_model", "fit_route_choice",
           "level_config", "load_choice_data", "mirror_states", "reliability_targets", "save_route_choice_model",
           "shielded_route_choice_model"]

STATE_KEYS = ("q", "goal", "centers", "velocities", "radii", "elapsed")
FAILED = -1.0


def level_config(env_id: str, **overrides: Any) -> EnvConfig:
    """The level's env settings under the composition's env arguments (and ``overrides``)."""
    if env_id not in LEVELS:
        raise ValueError(f"env_id must be one of {sorted(LEVELS)}, got {env_id!r}")
    return EnvConfig(**{**LEVELS[env_id].kwargs, **ROUTE_CHOICE_ENV_KWARGS, **overrides})


@dataclass
class ChoiceData(LabelledArrays):
    """Labelled states: ``observations (T, D)``, option ``values (T, K)``, the states themselves (``STATE_KEYS``)
    and whether the expert was acting when each was visited."""

    KIND = "route-choice data"

    observations: NDArray[np.float32]
    values: NDArray[np.float32]
    q: NDArray[np.float64]
    goal: NDArray[np.float64]
    centers: NDArray[np.float64]
    velocities: NDArray[np.float64]
    radii: NDArray[np.float64]
    elapsed: NDArray[np.int64]
    expert_acted: NDArray[np.bool_]


def load_choice_data(paths: list[str | Path]) -> ChoiceData:
    """Concatenated :class:`ChoiceData` of ``.npz`` files (plain arrays: loaded with ``allow_pickle=False``)."""
    return ChoiceData.load(paths)


class _Committed:
    """The expert's executor over a batch: each row's option, to its via-point until :func:`passed`, then (for
    good) the goal."""

    def __init__(self, config: EnvConfig, settings: ViaPoints) -> None:
        self.settings = settings
        self.controller = NullSpaceController(config.arm, config.controller_config)
        self.max_joint_speed = float(config.max_joint_speed)

    def start(self, task: Any, rows: NDArray[np.int64], choice: NDArray[np.int64], vias: NDArray[np.float64],
              phase_goal: NDArray[np.bool_]) -> None:
        """Fix ``rows``' via-points (from their present state) and clear their phase."""
        all_vias = self.settings.vias(task.positions[rows, -1], task.goal[rows], task.centers[rows],
                                      task.radii[rows], task.active[rows])
        vias[rows] = all_vias[np.arange(rows.size), choice[rows]]
        phase_goal[rows] = choice[rows] == 0

    def command(self, task: Any, vias: NDArray[np.float64], phase_goal: NDArray[np.bool_]) -> NDArray[np.float32]:
        ee = task.positions[:, -1]
        phase_goal |= passed(vias, ee, task.goal, self.settings.switch_radius)
        target = np.where(phase_goal[:, None], task.goal, vias)
        out = self.controller(task.q.copy(), target, task.centers.copy(), task.radii.copy(), task.velocities.copy(),
                              task.active.copy())
        return np.clip(out.joint_velocity / self.max_joint_speed, -1.0, 1.0).astype(np.float32)


class _Shielded:
    """The shield as the deployed composition applies it to a batch's normalized commands (see the module
    docstring): :meth:`agents.policies.shield.ShieldedPolicy.shielded_action`, on the task's state."""

    def __init__(self, config: EnvConfig, shield: ShieldConfig) -> None:
        self.config, self.shield = config, shield
        self.controller = NullSpaceController(config.arm, config.controller_config)
        self.spread = candidate_spread(config.arm.n_joints, shield.n_commands, shield.seed)

    def __call__(self, task: Any, proposal: NDArray[np.floating]) -> NDArray[np.float32]:
        goal_command = self.controller(task.q.copy(), task.goal.copy(), task.centers.copy(), task.radii.copy(),
                                       task.velocities.copy(), task.active.copy()).joint_velocity
        goal_command = np.clip(goal_command / self.config.max_joint_speed, -1.0, 1.0)
        applied, _ = shield_state(self.config, self.shield, self.spread, task.q, np.asarray(proposal, dtype=np.float64),
                                  goal_command, task.centers, task.velocities, task.radii, task.active)
        return applied.astype(np.float32)


class RouteChoiceLabeler:
    """``values(states) -> (M, K)``: each option's value from each state, by committed controller rollouts.

    With ``continuation`` (a chooser's scores, as a network's), an option's value is instead that of *choosing it
    now and holding it* ``hold`` steps, after which ``continuation`` re-chooses at every step, as the deployed
    memoryless composition does (:class:`~agents.policies.route_choice.RouteChoicePolicy` commands in both parts).
    That is the chooser's own option value ``Q(s, o)`` (one step of policy iteration over options): it credits an
    option by what the chooser makes of the states it leads to, not by a commitment the chooser never keeps.

    Args:
        config: the level's settings (:func:`level_config`).
        settings: the options.
        max_episode_steps: the episode limit the remaining steps are counted against.
        chunk: rows (states x options) rolled out together.
        shield: the shield executing each rollout's commands (``None``: the controller's commands as they are).
        continuation: the chooser that takes over after ``hold`` steps (``None``: the option is held to the goal).
        hold: with ``continuation``, the steps the option is held (>= 1).
    """

    def __init__(self, config: EnvConfig, settings: ViaPoints | None = None,
                 max_episode_steps: int = MAX_EPISODE_STEPS, chunk: int = 4096,
                 shield: ShieldConfig | None = None, continuation: Any = None, hold: int = 10) -> None:
        if not isinstance(hold, (int, np.integer)) or hold < 1:
            raise ValueError(f"hold must be an integer >= 1, got {hold!r}")
        if continuation is not None and not callable(continuation):
            raise ValueError(f"continuation must be a chooser's scores (callable), got {type(continuation)!r}")
        self.config = config
        self.settings = settings or ViaPoints()
        self.max_episode_steps = int(max_episode_steps)
        self.chunk = int(chunk)
        self.executor = _Committed(config, self.settings)
        self.shielded = _Shielded(config, shield) if shield is not None else None
        self.continuation = (RouteChoicePolicy(config, continuation, self.settings)
                             if continuation is not None else None)
        self.hold = int(hold)
        self.rollout_steps = 0

    def values(self, states: dict[str, NDArray[Any]]) -> NDArray[np.float32]:
        m = int(states["q"].shape[0])
        k = self.settings.n_options
        out = np.empty((m, k), dtype=np.float32)
        per_chunk = max(1, self.chunk // k)
        for start in range(0, m, per_chunk):
            rows = slice(start, min(m, start + per_chunk))
            out[rows] = self._values({key: states[key][rows] for key in STATE_KEYS})
        return out

    def _values(self, states: dict[str, NDArray[Any]]) -> NDArray[np.float32]:
        from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

        m, k = int(states["q"].shape[0]), self.settings.n_options
        n = m * k
        state_of = np.repeat(np.arange(m), k)
        options = [{"q0": states["q"][s], "goal": states["goal"][s], "centers": states["centers"][s],
                    "velocities": states["velocities"][s], "radii": states["radii"][s]} for s in state_of]
        venv = RedundantAvoidVectorEnv(num_envs=n, max_episode_steps=self.max_episode_steps, config=self.config)
        obs, _ = venv.reset(seed=0, options={"env_options": options})
        task = venv.task
        choice = np.tile(np.arange(k), m)
        vias, phase_goal = np.zeros((n, 2)), np.zeros(n, dtype=bool)
        if self.continuation is None:
            self.executor.start(task, np.arange(n), choice, vias, phase_goal)
        budget = self.max_episode_steps - states["elapsed"][state_of]
        value = np.full(n, FAILED)
        done = budget <= 0
        for step in range(1, int(budget.max(initial=0)) + 1):
            if self.continuation is None:
                command = self.executor.command(task, vias, phase_goal)
            elif step <= self.hold:
                command = self.continuation.command(obs, choice)
            else:
                command = self.continuation(obs)
            if self.shielded is not None:
                command = self.shielded(task, command)
            obs, _, terminated, truncated, info = venv.step(command)
            self.rollout_steps += int(np.count_nonzero(~done))
            success = np.asarray(info["is_success"], dtype=bool) & ~np.asarray(info["collided"], dtype=bool)
            new_success = success & ~done
            value[new_success] = 1.0 - step / self.max_episode_steps
            done |= terminated | truncated | (step >= budget)
            if done.all():
                break
        venv.close()
        return value.reshape(m, k).astype(np.float32)


def _label_job(job: tuple[dict[str, Any], ViaPoints, dict[str, NDArray[Any]], ShieldConfig | None, Any, int]
               ) -> NDArray[np.float32]:
    kwargs, settings, states, shield, continuation, hold = job
    return RouteChoiceLabeler(EnvConfig(**kwargs), settings, shield=shield, continuation=continuation,
                              hold=hold).values(states)


def label_in_parallel(config: EnvConfig, settings: ViaPoints, states: dict[str, NDArray[Any]],
                      workers: int, shield: ShieldConfig | None = None, continuation: Any = None,
                      hold: int = 10) -> NDArray[np.float32]:
    """:meth:`RouteChoiceLabeler.values` split over ``workers`` processes (1: in this process)."""
    m = int(states["q"].shape[0])
    if workers <= 1 or m < 2 * workers:
        return RouteChoiceLabeler(config, settings, shield=shield, continuation=continuation,
                                  hold=hold).values(states)
    parts = np.array_split(np.arange(m), workers)
    jobs = [(config.to_kwargs(), settings, {key: states[key][p] for key in STATE_KEYS}, shield, continuation, hold)
            for p in parts]
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return np.concatenate(list(pool.map(_label_job, jobs)))


def collect_route_choices(env_id: str = "RedundantAvoidLevel1-v0", seed: int = 0, n_envs: int = 64,
                          steps: int = 400, label_every: int = 5, learner: Any = None, beta: float = 0.0,
                          settings: ViaPoints | None = None, workers: int = 1, shield: ShieldConfig | None = None,
                          continuation: Any = None, hold: int = 10) -> tuple[ChoiceData, dict[str, Any]]:
    """Visit states of ``env_id`` (``n_envs`` rows, ``steps`` steps, autoreset) and label every
    ``label_every``-th one of each row. The expert acts where ``learner`` is ``None``, or in an episode with
    probability ``beta``; otherwise ``learner`` (scores ``(N, D) -> (N, K)``) chooses and the controller drives
    (through ``shield``, in the visits and the labelling rollouts, if given). With ``continuation`` the labels are
    that chooser's own option values (:class:`RouteChoiceLabeler`, ``hold`` steps held)."""
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    for name, value, low in (("n_envs", n_envs, 1), ("steps", steps, 1), ("label_every", label_every, 1),
                             ("workers", workers, 1)):
        if not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    if not 0.0 <= float(beta) <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {beta!r}")
    settings = settings or ViaPoints()
    config = level_config(env_id)
    started = time.perf_counter()
    venv = RedundantAvoidVectorEnv(num_envs=n_envs, config=config)
    obs, _ = venv.reset(seed=seed)
    task = venv.task
    rng = np.random.default_rng(seed)
    labeler = RouteChoiceLabeler(config, settings, shield=shield, continuation=continuation, hold=hold)
    shielded = _Shielded(config, shield) if shield is not None else None
    expert = _Committed(config, settings)
    network = RouteChoicePolicy(config, learner, settings) if learner is not None else None
    choice, vias, phase_goal = np.zeros(n_envs, dtype=np.int64), np.zeros((n_envs, 2)), np.zeros(n_envs, bool)
    expert_row = np.ones(n_envs, dtype=bool) if network is None else rng.random(n_envs) < beta
    pending = np.zeros(n_envs, dtype=bool)  # ended last step: restarted (their action ignored) by this one
    kept: dict[str, list[NDArray[Any]]] = {name: [] for name in (*STATE_KEYS, "observations", "expert_acted",
                                                                   "values")}
    outcomes = {"success": 0, "collided": 0, "episodes": 0}
    for _ in range(steps):
        fresh = (task.elapsed == 0) & ~pending
        known = np.full((n_envs, settings.n_options), np.nan, dtype=np.float32)  # labelled this step already
        if np.any(fresh & expert_row):
            rows = np.flatnonzero(fresh & expert_row)
            known[rows] = labeler.values(_states_of(task, rows))
            choice[rows] = np.argmax(known[rows], axis=1)
            expert.start(task, rows, choice, vias, phase_goal)
        label = ((task.elapsed + np.arange(n_envs)) % label_every == 0) & ~pending
        if np.any(label):
            rows = np.flatnonzero(label)
            for key, value in _states_of(task, rows).items():
                kept[key].append(value)
            kept["observations"].append(obs[rows])
            kept["expert_acted"].append(expert_row[rows])
            kept["values"].append(known[rows])
        action = expert.command(task, vias, phase_goal)
        if network is not None and not expert_row.all():
            learned = network(obs)
            action = np.where(expert_row[:, None], action, learned)
        if shielded is not None:
            action = shielded(task, action)
        obs, _, terminated, truncated, info = venv.step(action)
        ended = terminated | truncated
        ended = ended & ~pending
        outcomes["episodes"] += int(ended.sum())
        outcomes["success"] += int(np.count_nonzero(np.asarray(info["is_success"], dtype=bool)[ended]))
        outcomes["collided"] += int(np.count_nonzero(np.asarray(info["collided"], dtype=bool)[ended]))
        if network is not None and np.any(ended):
            expert_row[ended] = rng.random(int(ended.sum())) < beta
        pending = ended
    venv.close()
    states = {key: np.concatenate(kept[key]) for key in STATE_KEYS}
    label_started = time.perf_counter()
    values = np.concatenate(kept["values"])
    todo = np.flatnonzero(np.isnan(values[:, 0]))
    if todo.size:
        values[todo] = label_in_parallel(config, settings, {key: states[key][todo] for key in STATE_KEYS}, workers,
                                         shield, continuation, hold)
    data = ChoiceData(np.concatenate(kept["observations"]), values, **states,
                      expert_acted=np.concatenate(kept["expert_acted"]))
    record = {"env_id": env_id, "seed": seed, "n_envs": n_envs, "steps": steps, "label_every": label_every,
              "beta": beta, "learner": learner is not None, "states": len(data), "workers": workers,
              "visit_seconds": round(label_started - started, 1),
              "label_seconds": round(time.perf_counter() - label_started, 1),
              "behaviour": outcomes, "settings": settings.to_dict(),
              "shield": shield.to_dict() if shield is not None else None,
              "continuation": continuation is not None, "hold": hold if continuation is not None else None}
    return data, record


#: What :func:`failure_kind` calls a failed episode, in the order it checks.
FAILURE_KINDS = ("start unsolvable", "first choice fails", "dead state reached later", "failing option chosen later",
                 "no labelled wrong choice")


def failure_kind(choices: NDArray[np.int64], values: NDArray[np.floating]) -> str:
    """Why a failed episode failed, from its labelled states in order (``choices (L,)``: the chooser's option at
    each, ``values (L, K)``: every option's committed value there; the first is the episode's start):

    * ``"start unsolvable"``: no option works from the start (the option set's loss);
    * ``"first choice fails"``: one does, but not the one chosen (the chooser's loss at the start);
    * ``"dead state reached later"`` / ``"failing option chosen later"``: the first choice works, and the first
      later labelled state where things go wrong has no working option / a working option not chosen;
    * ``"no labelled wrong choice"``: none of the labelled states shows the error (it fell between them)."""
    choices, values = np.asarray(choices), np.asarray(values)
    if choices.ndim != 1 or values.ndim != 2 or len(choices) != len(values) or len(choices) == 0:
        raise ValueError(f"choices (L,) and values (L, K) must be of one non-zero length, got {choices.shape} and "
                         f"{values.shape}")
    works = values > FAILED
    if not works[0].any():
        return FAILURE_KINDS[0]
    if not works[0, choices[0]]:
        return FAILURE_KINDS[1]
    for chosen, row in zip(choices[1:], works[1:], strict=True):
        if not row.any():
            return FAILURE_KINDS[2]
        if not row[chosen]:
            return FAILURE_KINDS[3]
    return FAILURE_KINDS[4]


def failure_breakdown(env_id: str, scores: Any, settings: ViaPoints | None = None, n_episodes: int = 1000,
                      seed: int = 0, label_every: int = 5, shield: ShieldConfig | None = None,
                      workers: int = 1) -> dict[str, Any]:
    """Where a route chooser loses: the first episode of each of ``n_episodes`` sub-envs (row ``i`` seeded
    ``seed + i``) run by the composition (``scores`` choosing, the controller, or ``shield``, executing), every
    ``label_every``-th state labelled with each option's committed value (:class:`RouteChoiceLabeler`, the same
    executor), each failure sorted by :func:`failure_kind`. Also: how often the choice works where some option does,
    at the starts and over all labelled states."""
    integer_in_range("n_episodes", n_episodes, 1)
    integer_in_range("label_every", label_every, 1)
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    settings = settings or ViaPoints()
    config = level_config(env_id)
    network = RouteChoicePolicy(config, scores, settings)
    shielded = _Shielded(config, shield) if shield is not None else None
    venv = RedundantAvoidVectorEnv(num_envs=n_episodes, config=config)
    obs, _ = venv.reset(seed=seed)
    task = venv.task
    alive = np.ones(n_episodes, dtype=bool)
    outcome = np.zeros(n_episodes, dtype=np.int64)  # 1 success, 2 collision, 3 neither (time out)
    visited: list[tuple[int, int]] = []  # (row, its choice) of each labelled state, in step order
    states: dict[str, list[NDArray[Any]]] = {key: [] for key in STATE_KEYS}
    for _ in range(MAX_EPISODE_STEPS):
        action = network(obs)
        rows = np.flatnonzero(alive & (task.elapsed % label_every == 0))
        visited.extend((int(r), int(network.last_choice[r])) for r in rows)
        for key, value in _states_of(task, rows).items():
            states[key].append(value)
        if shielded is not None:
            action = shielded(task, action)
        obs, _, terminated, truncated, info = venv.step(action)
        ended = (terminated | truncated) & alive
        success = np.asarray(info["is_success"], dtype=bool)
        collided = np.asarray(info["collided"], dtype=bool)
        outcome[ended] = np.where(success[ended], 1, np.where(collided[ended], 2, 3))
        alive &= ~ended
        if not alive.any():
            break
    venv.close()
    values = label_in_parallel(config, settings, {key: np.concatenate(states[key]) for key in STATE_KEYS},
                               workers, shield)
    by_row: dict[int, list[int]] = {}
    for index, (row, _) in enumerate(visited):
        by_row.setdefault(row, []).append(index)
    choice = np.array([c for _, c in visited], dtype=np.int64)
    kinds = {kind: {"timeout": 0, "collision": 0} for kind in FAILURE_KINDS}
    for row in np.flatnonzero(outcome != 1):
        kind = failure_kind(choice[by_row[row]], values[by_row[row]])
        kinds[kind]["collision" if outcome[row] == 2 else "timeout"] += 1
    works = values > FAILED
    solvable = works.any(axis=1)
    picked = works[np.arange(len(choice)), choice]
    starts = np.array([by_row[row][0] for row in range(n_episodes)])
    return {"env_id": env_id, "episodes": n_episodes, "seed": seed, "label_every": label_every,
            "success": float(np.mean(outcome == 1)), "collisions": float(np.mean(outcome == 2)),
            "timeouts": float(np.mean(outcome == 3)), "failures": kinds,
            "starts_solvable": float(solvable[starts].mean()),
            "first_choice_works": float(picked[starts][solvable[starts]].mean()),
            "labelled_states": int(len(choice)), "choice_works": float(picked[solvable].mean()),
            "shield": shield.to_dict() if shield is not None else None, "settings": settings.to_dict()}


def command_shield(margin: float | None, n_commands: int = 16) -> ShieldConfig | None:
    """The shield as a route's executor (it takes the controller's command to the option as its proposal) at
    ``margin``; ``None`` for no margin: the controller executes as it is."""
    if margin is None:
        return None
    return ShieldConfig(margin=margin, n_commands=n_commands, inner_output="command")


def diagnose_model(folder: str | Path, env_id: str = "RedundantAvoidLevel1-v0", n_episodes: int = 1000,
                   seed: int = 7_000_000, label_every: int = 5, workers: int = 1,
                   shield: ShieldConfig | None = None) -> dict[str, Any]:
    """:func:`failure_breakdown` of a route-choice model folder, its options read from its ``config.json`` (checked
    as deployment checks it). ``shield``: the executor; ``None``: the model's own shield if it has one (a shielded
    model is run and labelled as deployed), else the controller."""
    from agents.policies.env_wrappers import env_wrapper_of
    from agents.policies.model_files import load_mlp_policy

    network = load_mlp_policy(folder)
    wrapper = env_wrapper_of(network.config) or {}
    if "route_choice" not in wrapper:
        raise ValueError(f"model {folder}: not a route_choice model (env_wrapper {list(wrapper)})")
    if shield is None and "shield" in wrapper:
        shield = ShieldConfig.from_dict(wrapper["shield"])
    report = failure_breakdown(env_id, network, ViaPoints.from_dict(wrapper["route_choice"]), n_episodes, seed,
                               label_every, shield, workers)
    return {**report, "model": str(folder)}


def mirror_states(states: dict[str, NDArray[Any]]) -> dict[str, NDArray[Any]]:
    """Each state reflected across its own base–goal line: the state-space twin of the mirrored copies the fit adds
    (:func:`~agents.policies.route_choice.goal_frame_features`' signs, :meth:`ViaPoints.mirror_values`). The goal
    stays, the obstacles' centres and velocities reflect, and the joint angles become ``2 φ − 2 β − q_1`` and
    ``−q_i`` (``φ`` the goal's bearing, ``β`` the arm's base angle), so that every joint reflects. The labels of
    the reflected states equal the mirrored labels exactly (tested), which is what makes the mirrored copies right."""
    from redundant_avoid_env.arm import BASE_ANGLE

    goal = np.asarray(states["goal"], dtype=np.float64)
    phi = np.arctan2(goal[:, 1], goal[:, 0])
    c, s = np.cos(2.0 * phi), np.sin(2.0 * phi)

    def reflect(points: NDArray[np.float64]) -> NDArray[np.float64]:  # (N, ..., 2) across the line at phi
        shape = (-1,) + (1,) * (points.ndim - 2)
        cc, ss = c.reshape(shape), s.reshape(shape)
        return np.stack([cc * points[..., 0] + ss * points[..., 1], ss * points[..., 0] - cc * points[..., 1]],
                        axis=-1)

    q = np.array(states["q"], dtype=np.float64)
    q[:, 0] = 2.0 * phi - 2.0 * BASE_ANGLE - q[:, 0]
    q[:, 1:] = -q[:, 1:]
    return {**states, "q": q, "goal": reflect(goal), "centers": reflect(np.asarray(states["centers"], np.float64)),
            "velocities": reflect(np.asarray(states["velocities"], np.float64))}


def _states_of(task: Any, rows: NDArray[np.int64]) -> dict[str, NDArray[Any]]:
    return {"q": task.q[rows].copy(), "goal": task.goal[rows].copy(), "centers": task.centers[rows].copy(),
            "velocities": task.velocities[rows].copy(), "radii": task.radii[rows].copy(),
            "elapsed": task.elapsed[rows].astype(np.int64)}


def reliability_targets(values: NDArray[np.floating], speed_weight: float = 1.0) -> NDArray[np.float32]:
    """The regression targets of option ``values``: a working option's ``v = 1 − T/T_max`` becomes
    ``(1 − w) + w v`` (``w = speed_weight`` in [0, 1]), a failed one stays ``−1``.

    Why: the regressed score estimates ``P (1 − w + w v̄) − (1 − P)`` for an option that works with probability
    ``P``. At ``w = 1`` (the labels as they are) a fast, doubtful option can outscore a slow, sure one (``P = 0.8,
    v̄ = 0.8`` gives 0.44; ``P = 0.95, v̄ = 0.3`` gives 0.235), although success is what is scored; a smaller ``w``
    ranks by ``P`` first and by speed only among options about equally sure. ``w = 1`` returns the values
    unchanged, bit for bit."""
    w = float(speed_weight)
    if not (np.isfinite(w) and 0.0 <= w <= 1.0):
        raise ValueError(f"speed_weight must be a number in [0, 1], got {speed_weight!r}")
    values = np.asarray(values, dtype=np.float32)
    works = values > FAILED  # at w = 1: 0 + 1 * v, exactly v
    return np.where(works, np.float32(1.0 - w) + np.float32(w) * values, np.float32(FAILED)).astype(np.float32)


def fit_route_choice(data: ChoiceData, config: EnvConfig, settings: ViaPoints | None = None,
                     hidden: tuple[int, ...] = (256, 256), epochs: int = 100, seed: int = 0, mirror: bool = True,
                     speed_weight: float = 1.0, **kwargs: Any) -> tuple[Any, dict[str, float]]:
    """An MLP regressed on the option values from what the chooser reads (``settings.inputs``), with each state's
    mirror image added (``mirror``, goal-frame inputs only: :func:`~agents.policies.route_choice.goal_frame_features`);
    and how often its argmax picks a working option on the (unmirrored) training states. ``speed_weight``: how
    much a working option's speed counts beside its working at all (:func:`reliability_targets`; 1: the values as
    labelled)."""
    from agents.policies.route_choice import goal_frame_features
    from agents.training.route_distillation import fit_mlp

    y = reliability_targets(data.values, speed_weight)  # checked before any work
    settings = settings or ViaPoints()
    if settings.inputs == "observation":
        x, sign = data.observations.astype(np.float32), None
    else:
        x, sign = goal_frame_features(config.observation_layout, np.asarray(config.link_lengths), data.observations)
    if mirror and sign is not None:
        x, y = np.concatenate([x, x * sign]), np.concatenate([y, settings.mirror_values(y)])
    policy, record = fit_mlp(x, y, hidden, epochs, seed=seed, **kwargs)
    n = len(data)
    solvable = data.values.max(axis=1) > FAILED
    picked = np.argmax(policy(x[:n]), axis=1)
    works = data.values[np.arange(n), picked] > FAILED
    record.update(solvable=float(solvable.mean()), picks_working=float(works[solvable].mean()),
                  mirrored=bool(mirror and sign is not None))
    if speed_weight != 1.0:  # recorded only where used: the records of earlier fits stay as they were
        record["speed_weight"] = float(speed_weight)
    return policy, record


def save_route_choice_model(folder: str | Path, policy: Any, settings: ViaPoints, env_id: str, source: str,
                            record: dict[str, Any]) -> Path:
    """Write the network as ``mlp-v1`` with its composition ``env_wrapper: {"route_choice": settings}``."""
    from agents.policies.model_files import save_mlp_policy

    return save_mlp_policy(folder, policy, ROUTE_CHOICE_ENV_KWARGS, "route-choice-distillation", source,
                           env_id=env_id, extra_config={**record, "env_wrapper": {"route_choice": settings.to_dict()},
                                                        "deterministic": True})


def shielded_route_choice_model(source: str | Path, folder: str | Path, shield: dict[str, Any],
                                command: str) -> Path:
    """The route-choice network of ``source`` deployed with the shield executing its choice: the same weights,
    ``env_wrapper: {"route_choice": ..., "shield": {**shield, "inner_output": "command"}}`` (checked)."""
    return _derived_model(source, folder, command, "shielded_from",
                          lambda wrapper: {**wrapper, "shield": {**shield, "inner_output": "command"}})


def filtered_route_choice_model(source: str | Path, folder: str | Path, top_k: int, fallback: str,
                                command: str) -> Path:
    """The route-choice network of ``source`` deployed with test-time filtering
    (:mod:`agents.policies.route_filter`): the same weights, its ``route_choice`` settings with ``filter_top_k``
    and ``filter_fallback``."""
    return _derived_model(source, folder, command, "filtered_from", lambda wrapper: {
        "route_choice": {**wrapper["route_choice"], "filter_top_k": top_k, "filter_fallback": fallback}})


def _derived_model(source: str | Path, folder: str | Path, command: str, origin: str, compose: Any) -> Path:
    """A new model folder with ``source``'s weights (an unshielded, unfiltered route_choice model) and the
    composition ``compose(its env_wrapper)`` (checked), recording where it came from and the ``command``."""
    from agents.policies.env_wrappers import check_env_wrapper, env_wrapper_of
    from agents.policies.model_files import MLP_FORMAT_KEYS, load_mlp_policy, save_mlp_policy

    policy = load_mlp_policy(source)
    wrapper = env_wrapper_of(policy.config) or {}
    if list(wrapper) != ["route_choice"] or wrapper["route_choice"].get("filter_top_k"):
        raise ValueError(f"{source}: not a route_choice model without a shield or a filter (env_wrapper {wrapper})")
    composed = check_env_wrapper(compose(wrapper))
    record = {k: v for k, v in policy.config.items() if k not in MLP_FORMAT_KEYS}
    record.update(env_wrapper=composed, command=command, source_command=policy.config.get("command"),
                  **{origin: str(source)})
    return save_mlp_policy(folder, policy, policy.config.get("env_kwargs", ROUTE_CHOICE_ENV_KWARGS),
                           str(policy.config.get("trained_by", "route-choice-distillation")),
                           str(policy.config.get("source", "scripts/route_choice.py")),
                           env_id=str(policy.config.get("env_id", "RedundantAvoidLevel1-v0")), extra_config=record)

