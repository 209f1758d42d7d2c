"""Teacher demonstrations across processes, and DAgger relabelling, as plain arrays saved to ``.npz`` (no pickles).

::

    from agents.training.demonstrations import collect_demonstrations, Demonstrations
    demos = collect_demonstrations("planner", "RedundantAvoidLevel2-v0", episodes=400, seed=100, workers=2,
                                   env_kwargs={"link_features": True, "obstacle_side_features": True})
    demos.save("runs/level2_demos.npz"); demos = Demonstrations.load("runs/level2_demos.npz")
    # DAgger: the learner acts, the planner labels the states it visits (planning from the current state)
    more = collect_demonstrations("planner", "RedundantAvoidLevel2-v0", 200, seed=200, learner=mlp_policy)

Every worker runs its own :class:`~redundant_avoid_env.vector_env.RedundantAvoidVectorEnv` of ``n_envs`` sub-envs
(worker ``w`` seeded ``seed + w · n_envs``, sub-env ``i`` of it ``+ i``), in ``residual`` mode with the
planner's ``residual_scale = 2`` (the action ``(d − c) / 2`` turns the controller's command ``c`` into any
command ``d``), with the level's registered arguments and the observation options of ``env_kwargs``. The teacher
reads the first :attr:`~redundant_avoid_env.observation.ObservationLayout.base_size` entries (no link or side
features: the blocks options add come last), so one run records, per step:

| array | shape | what |
|---|---|---|
| ``observations`` | ``(T, D)`` float32 | the residual-mode observation with the options |
| ``actions`` | ``(T, n)`` float32 | the teacher's residual action at scale 2 (a residual policy of scale ``s`` is fitted on ``clip((commands − c) / s, −1, 1)``) |
| ``commands`` | ``(T, n)`` float32 | the command it applies, ``clip(c + 2 a, −1, 1)`` (the direct policy's target) |
| ``executed`` | ``(T, n)`` float32 | the residual action executed (the teacher's, or the learner's in DAgger) |
| ``rewards``, ``returns`` | ``(T,)`` float32 | the step's reward and its discounted return to the episode's end |
| ``dones``, ``teacher_acted`` | ``(T,)`` bool | episode ends here; the teacher's action was executed |
| ``episode`` | ``(T,)`` int64 | the step's episode (index into the ``episode_*`` arrays) |
| ``episode_success``, ``episode_collided``, ``episode_length`` | ``(E,)`` | per finished episode |

Only finished episodes are kept. A direct (``joint_velocity``) policy's observation is the residual one without
the ``controller_command`` block (:func:`direct_observations`); the learner of a DAgger round may be either kind.

DAgger labels: the planner keeps its plan while the learner stays within ``replan_tolerance`` (rad, any joint) of
it (its label then steers back onto the plan) and replans from the current state, warm-started, once the learner
has left it (or an obstacle deviates from its prediction, as always), at most every ``min_replan_steps``; a
learner's collision ends its episode (``terminate_on_collision``) so that no state inside an obstacle is labelled.
"""

from __future__ import annotations

import json
import multiprocessing
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

from agents.policies.baseline import FULL_AUTHORITY_ENV_KWARGS

__all__ = ["COLLECTION_ENV_KWARGS", "DEMO_ARRAYS", "Demonstrations", "collect_demonstrations",
           "collection_env_kwargs", "direct_observations", "level_policy_env_kwargs"]

#: The collection env's action settings: the planner's (full authority of the residual over the controller).
COLLECTION_ENV_KWARGS = {**FULL_AUTHORITY_ENV_KWARGS, "residual_gate": "none"}
#: Env arguments of a learner that shape the observation (kept from ``env_kwargs``); the rest is the level's.
OBSERVATION_OPTIONS = ("link_features", "obstacle_side_features")
DEMO_ARRAYS = ("observations", "actions", "commands", "executed", "rewards", "returns", "dones", "teacher_acted",
               "episode", "episode_success", "episode_collided", "episode_length")


@dataclass
class Demonstrations:
    """Recorded steps (see the module docstring for the arrays); ``meta`` is JSON-able provenance."""

    observations: NDArray[np.float32]
    actions: NDArray[np.float32]
    commands: NDArray[np.float32]
    executed: NDArray[np.float32]
    rewards: NDArray[np.float32]
    returns: NDArray[np.float32]
    dones: NDArray[np.bool_]
    teacher_acted: NDArray[np.bool_]
    episode: NDArray[np.int64]
    episode_success: NDArray[np.bool_]
    episode_collided: NDArray[np.bool_]
    episode_length: NDArray[np.int64]
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.observations.shape[0])

    @property
    def n_episodes(self) -> int:
        return int(self.episode_success.size)

    @property
    def success_rate(self) -> float:
        return float(self.episode_success.mean()) if self.n_episodes else 0.0

    @property
    def collision_rate(self) -> float:
        return float(self.episode_collided.mean()) if self.n_episodes else 0.0

    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` of plain arrays (``meta`` as a JSON string); readable with ``allow_pickle=False``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(self, name) for name in DEMO_ARRAYS}
        np.savez_compressed(path, **arrays, meta=np.array(json.dumps(self.meta, default=str)))
        return path

    @classmethod
    def load(cls, path: str | Path) -> Demonstrations:
        with np.load(Path(path), allow_pickle=False) as data:
            missing = [name for name in (*DEMO_ARRAYS, "meta") if name not in data.files]
            if missing:
                raise ValueError(f"{path} is not a demonstrations file: it lacks {missing}")
            arrays = {name: data[name] for name in DEMO_ARRAYS}
            meta = json.loads(str(data["meta"]))
        return cls(**arrays, meta=meta)

    @classmethod
    def concatenate(cls, parts: Sequence[Demonstrations]) -> Demonstrations:
        """One set from several (episode indices renumbered); ``meta["parts"]`` keeps each part's meta."""
        if not parts:
            raise ValueError("need at least one Demonstrations to concatenate")
        widths = {p.observations.shape[1] for p in parts}
        if len(widths) != 1:
            raise ValueError(f"demonstrations of different observation sizes {sorted(widths)} cannot be joined")
        offsets = np.cumsum([0] + [p.n_episodes for p in parts[:-1]])
        arrays: dict[str, Any] = {}
        for name in DEMO_ARRAYS:
            values = [getattr(p, name) for p in parts]
            if name == "episode":
                values = [v + o for v, o in zip(values, offsets, strict=True)]
            arrays[name] = np.concatenate(values)
        return cls(**arrays, meta={"parts": [p.meta for p in parts]})


def collection_env_kwargs(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The collection env's arguments: the level's, the observation options of ``env_kwargs`` (the other
    entries of ``env_kwargs`` that do not belong to the policy, e.g. ``scenario``, also apply) and
    :data:`COLLECTION_ENV_KWARGS`."""
    from agents.evaluation.harness import level_of

    level = level_of(env_id)
    extra = {k: v for k, v in dict(env_kwargs or {}).items()
             if k not in ("action_mode", "residual_scale", "residual_gate")}
    return {**extra, **level.kwargs, **COLLECTION_ENV_KWARGS}


def level_policy_env_kwargs(env_id: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The env arguments a policy trained on the level ``env_id`` records: ``env_kwargs`` without the level's own
    (``env_id`` implies them; the evaluation sets them for the level's episodes, so they must not come twice)."""
    from agents.evaluation.harness import level_of

    own = level_of(env_id).kwargs
    return {k: v for k, v in env_kwargs.items() if k not in own}


def direct_observations(observations: NDArray[np.floating], layout: Any) -> NDArray[np.float32]:
    """The ``joint_velocity``-mode observation of residual-mode ``observations``: without the controller's
    command (every other block is the same in both modes)."""
    where = layout.slices["controller_command"]
    obs = np.asarray(observations)
    return np.concatenate((obs[..., : where.start], obs[..., where.stop:]), axis=-1).astype(np.float32)


# ----------------------------------------------------------------------------------------------------------
# Teachers
# ----------------------------------------------------------------------------------------------------------


class _Labeler:
    """The teacher as a labeller of states it may not have chosen (a :class:`agents.policies.planner.PlannerPolicy` is
    told which rows start an episode and re-anchored on the state the learner reached)."""

    def __init__(self, teacher: Any, layout: Any, replan_tolerance: float, min_replan_steps: int = 1) -> None:
        self.teacher = teacher
        self.layout = layout
        self.replan_tolerance = float(replan_tolerance)
        self.min_replan_steps = int(min_replan_steps)
        self.is_planner = hasattr(teacher, "rows") and hasattr(teacher, "_act")

    def __call__(self, observation: NDArray[np.float32], starts: NDArray[np.bool_]) -> NDArray[np.float32]:
        if self.is_planner:
            from agents.policies.planner import _wrap

            rows = self.teacher.rows
            if len(rows) == observation.shape[0]:
                q = self.layout.joint_angles(observation)
                for i, row in enumerate(rows):
                    if starts[i] or row is None:
                        rows[i] = None
                        continue
                    row.expected_q = q[i].copy()  # where the executed action (maybe the learner's) led
                    if row.steps_since_plan + 1 < self.min_replan_steps:
                        # A learner far off every plan would have the planner replan (and retry with its
                        # larger budget) at each step: in between, the label tracks the last plan (or is the
                        # controller's command, the planner's safety layer, where that plan is unsafe).
                        row.force_replan = False
                    elif row.plan is not None:
                        expected = row.plan.steps[min(row.step + 1, row.plan.steps.shape[0] - 1)]
                        if np.max(np.abs(_wrap(q[i] - expected))) > self.replan_tolerance:
                            row.force_replan = True
        return np.asarray(self.teacher(observation), dtype=np.float32)


def _build_teacher(name: str, env: Any, seed: int) -> Any:
    # the object itself (the labeller reaches into its rows), as agents.policies.registry builds it
    if name == "planner":
        from agents.policies.planner import make_planner_policy
        from redundant_avoid_env.config import config_of

        config = config_of(env)
        policy, _ = make_planner_policy(seed, link_lengths=tuple(config.link_lengths),
                                        max_joint_speed=config.max_joint_speed,
                                        workspace_half_width=config.workspace_half_width,
                                        base_keepout=config.base_keepout)
        return policy
    from agents.policies.registry import resolve_policy

    return resolve_policy(name, seed).build(env)


# ----------------------------------------------------------------------------------------------------------
# Collection
# ----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Job:
    teacher: str
    env_kwargs: dict[str, Any]
    max_episode_steps: int
    episodes: int
    n_envs: int
    seed: int
    learner: Any  # an agents.policies.model_files.MlpPolicy (picklable arrays) or None
    learner_mode: str
    learner_scale: float
    teacher_fraction: float
    replan_tolerance: float
    min_replan_steps: int
    action_noise: float
    gamma: float


def _discounted(rewards: NDArray[np.float64], dones: NDArray[np.bool_], gamma: float) -> NDArray[np.float64]:
    returns = np.zeros_like(rewards)
    running = np.zeros(rewards.shape[1])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * running * (1.0 - dones[t])
        returns[t] = running
    return returns


def _run_job(job: _Job) -> Demonstrations:
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    n_envs = max(1, min(job.n_envs, job.episodes))
    venv = RedundantAvoidVectorEnv(num_envs=n_envs, autoreset_mode=AutoresetMode.SAME_STEP,
                                   max_episode_steps=job.max_episode_steps, **job.env_kwargs)
    layout = venv.observation_layout
    teacher_kwargs = {k: v for k, v in job.env_kwargs.items() if k not in OBSERVATION_OPTIONS}
    teacher_env = RedundantAvoidVectorEnv(num_envs=1, **teacher_kwargs)
    teacher_layout = teacher_env.observation_layout
    labeler = _Labeler(_build_teacher(job.teacher, teacher_env, job.seed), teacher_layout, job.replan_tolerance,
                       job.min_replan_steps if job.learner is not None else 1)
    teacher_env.close()
    scale = venv.settings.residual_scale
    rng = np.random.default_rng(job.seed)
    quota = np.full(n_envs, job.episodes // n_envs)
    quota[: job.episodes % n_envs] += 1
    finished = np.zeros(n_envs, dtype=np.int64)

    obs, _ = venv.reset(seed=job.seed)
    starts = np.ones(n_envs, dtype=bool)
    teacher_rows = rng.random(n_envs) < job.teacher_fraction if job.learner is not None else np.ones(n_envs, bool)
    episode_of = np.arange(n_envs, dtype=np.int64)  # the running episode of each sub-env (worker-local ids)
    next_id = n_envs
    record: dict[str, list[NDArray[Any]]] = {name: [] for name in
                                             ("obs", "label", "command", "executed", "reward", "done", "teacher",
                                              "episode")}
    results: dict[int, tuple[bool, bool, int]] = {}
    steps = np.zeros(n_envs, dtype=np.int64)
    while np.any(finished < quota):
        label = labeler(obs[:, : teacher_layout.size], starts)
        controller = layout.controller_command(obs)
        command = np.clip(controller + scale * label.astype(np.float64), -1.0, 1.0)
        executed = label
        if job.learner is not None:
            if job.learner_mode == "joint_velocity":
                direct = np.asarray(job.learner(direct_observations(obs, layout)), dtype=np.float64)
                learned = np.clip((direct - controller) / scale, -1.0, 1.0).astype(np.float32)
            else:  # its residual at its own scale, as the collection's residual (scale 2) that applies the same
                own = np.asarray(job.learner(obs), dtype=np.float64)
                applied = np.clip(controller + job.learner_scale * own, -1.0, 1.0)
                learned = np.clip((applied - controller) / scale, -1.0, 1.0).astype(np.float32)
            executed = np.where(teacher_rows[:, None], label, learned).astype(np.float32)
        elif job.action_noise > 0:  # DART: the teacher's own action, perturbed; it labels where that leads
            noise = rng.normal(0.0, job.action_noise, label.shape)
            executed = np.clip(label + noise, -1.0, 1.0).astype(np.float32)
        record["obs"].append(obs.copy())
        record["label"].append(label)
        record["command"].append(command.astype(np.float32))
        record["executed"].append(executed)
        record["teacher"].append(teacher_rows.copy())
        record["episode"].append(episode_of.copy())
        obs, reward, terminated, truncated, info = venv.step(executed)
        steps += 1
        done = terminated | truncated
        record["reward"].append(np.asarray(reward, dtype=np.float64))
        record["done"].append(done.copy())
        starts = done.copy()
        for i in np.flatnonzero(done):
            final = info["final_info"]
            if finished[i] < quota[i]:
                results[int(episode_of[i])] = (bool(final["is_success"][i]), bool(final["collided"][i]),
                                               int(steps[i]))
                finished[i] += 1
            episode_of[i], next_id = next_id, next_id + 1
            steps[i] = 0
            if job.learner is not None:
                teacher_rows[i] = rng.random() < job.teacher_fraction
    venv.close()

    rewards = np.stack(record["reward"])
    dones = np.stack(record["done"])
    returns = _discounted(rewards, dones, job.gamma)
    episode = np.stack(record["episode"])
    keep = np.isin(episode, np.fromiter(results, dtype=np.int64))  # finished, within the quota
    ids = np.array(sorted(results), dtype=np.int64)
    renumber = {int(e): j for j, e in enumerate(ids)}

    def flat(name: str) -> NDArray[Any]:
        return np.stack(record[name])[keep]

    episode_flat = np.array([renumber[int(e)] for e in episode[keep]], dtype=np.int64)
    outcome = np.array([results[int(e)] for e in ids], dtype=np.int64).reshape(-1, 3)
    return Demonstrations(
        observations=flat("obs").astype(np.float32), actions=flat("label").astype(np.float32),
        commands=flat("command").astype(np.float32), executed=flat("executed").astype(np.float32),
        rewards=rewards[keep].astype(np.float32), returns=returns[keep].astype(np.float32), dones=dones[keep],
        teacher_acted=flat("teacher").astype(bool), episode=episode_flat,
        episode_success=outcome[:, 0].astype(bool), episode_collided=outcome[:, 1].astype(bool),
        episode_length=outcome[:, 2].astype(np.int64))


def collect_demonstrations(
    teacher: str = "planner",
    env_id: str = "RedundantAvoidLevel1-v0",
    episodes: int = 100,
    seed: int = 0,
    workers: int = 2,
    n_envs: int = 16,
    env_kwargs: Mapping[str, Any] | None = None,
    learner: Callable[[NDArray[np.float32]], NDArray[np.float32]] | None = None,
    learner_mode: str = "residual",
    learner_scale: float = 2.0,
    teacher_fraction: float = 0.0,
    replan_tolerance: float = 0.1,
    min_replan_steps: int = 4,
    action_noise: float = 0.0,
    gamma: float = 0.99,
) -> Demonstrations:
    """Run ``teacher`` (a registered policy name; ``"planner"`` by default) on ``episodes`` episodes of the level
    ``env_id`` across ``workers`` processes and return what it did (see the module docstring).

    Args:
        env_kwargs: observation options of the learner (``link_features``, ``obstacle_side_features``); any other
            episode argument applies too, but the level's own arguments and the collection's action settings
            (:data:`COLLECTION_ENV_KWARGS`) win.
        learner: DAgger: this policy acts (an :class:`agents.policies.model_files.MlpPolicy` or any picklable batched
            callable) and the teacher only labels, except on episodes drawn with probability
            ``teacher_fraction``, where the teacher acts (DAgger's β).
        learner_mode: ``"residual"`` (the learner's action is the residual, scale 2) or ``"joint_velocity"``
            (it sees the observation without the controller's command and gives the command itself).
        learner_scale: the ``residual_scale`` a residual learner was trained with (its action is applied as
            ``clip(c + learner_scale · a, −1, 1)``).
        replan_tolerance: see the module docstring.
        min_replan_steps: with a learner, at least this many steps between the replans a deviation (or an
            unsafe plan) asks for (obstacles deviating from their prediction still replan at once).
        action_noise: without a learner, execute the teacher's action plus Gaussian noise of this standard
            deviation (DART, Laskey et al. 2017: the teacher labels the states its perturbed actions reach, which
            costs no replanning while they stay within ``replan_tolerance`` of its plan).
        gamma: discount of ``returns``.
    """
    from agents.evaluation.harness import level_of

    for name, value, low in (("episodes", episodes, 1), ("workers", workers, 1), ("n_envs", n_envs, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    if learner_mode not in ("residual", "joint_velocity"):
        raise ValueError(f"learner_mode must be 'residual' or 'joint_velocity', got {learner_mode!r}")
    if not (np.isfinite(learner_scale) and 0.0 < learner_scale <= 2.0):
        raise ValueError(f"learner_scale must be in (0, 2], got {learner_scale!r}")
    if not 0.0 <= teacher_fraction <= 1.0:
        raise ValueError(f"teacher_fraction must be in [0, 1], got {teacher_fraction!r}")
    if not (np.isfinite(replan_tolerance) and replan_tolerance > 0):
        raise ValueError(f"replan_tolerance must be a finite number > 0, got {replan_tolerance!r}")
    if not (np.isfinite(action_noise) and action_noise >= 0):
        raise ValueError(f"action_noise must be a finite number >= 0, got {action_noise!r}")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
    level = level_of(env_id)
    kwargs = collection_env_kwargs(env_id, env_kwargs)
    if learner is not None:  # no labels from inside an obstacle: a learner's collision ends its episode
        kwargs["terminate_on_collision"] = True
    workers = int(min(workers, episodes))
    share = np.full(workers, episodes // workers)
    share[: episodes % workers] += 1
    jobs = [_Job(teacher, kwargs, level.max_episode_steps, int(share[w]), int(n_envs), int(seed + w * n_envs),
                 learner, learner_mode, float(learner_scale), float(teacher_fraction), float(replan_tolerance),
                 int(min_replan_steps),
                 float(action_noise), float(gamma)) for w in range(workers)]
    started = time.perf_counter()
    if workers == 1:
        parts = [_run_job(jobs[0])]
    else:
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else None
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method)) as pool:
            parts = list(pool.map(_run_job, jobs))
    demos = Demonstrations.concatenate(parts)
    demos.meta = {"teacher": teacher, "env_id": env_id, "episodes": int(episodes), "seed": int(seed),
                  "workers": workers, "n_envs": int(n_envs), "env_kwargs": {k: v for k, v in kwargs.items()},
                  "learner": None if learner is None else learner_mode, "teacher_fraction": float(teacher_fraction),
                  "replan_tolerance": float(replan_tolerance), "min_replan_steps": int(min_replan_steps),
                  "action_noise": float(action_noise),
                  "gamma": float(gamma),
                  "wall_time_s": round(time.perf_counter() - started, 2), "steps": len(demos),
                  "success_rate": demos.success_rate, "collision_rate": demos.collision_rate}
    return demos

