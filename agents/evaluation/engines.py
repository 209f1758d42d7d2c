"""The two engines behind :func:`agents.evaluation.harness.evaluate`: ``env`` (:func:`run_episodes`, any policy on
the vector env, sub-env ``i`` seeded ``seed + i``) and ``rollout`` (:func:`run_rollout`, the baseline's batched
rollouts of :mod:`redundant_avoid_env.evaluation`, split over worker processes), and the instances they run."""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.config import EnvConfig
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController
from redundant_avoid_env.evaluation import EpisodeResults, episode_quota, rollout_report, rollout_strict
from redundant_avoid_env.info import step_values
from redundant_avoid_env.obstacles import keepout_radii
from redundant_avoid_env.scenarios import Instance, StrictSampling, sample_strict_instance
from redundant_avoid_env.task import END_EFFECTOR_MODES
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

__all__ = ["EvaluationRun", "RolloutJob", "base_keepout", "concatenate_results", "default_workers", "run_episodes",
           "run_rollout", "sample_strict", "stack_instances"]

#: ``predict(observations (N, obs_dim)) -> actions (N, n)``.
PredictFn = Callable[[NDArray[np.float32]], NDArray[np.float32]]
BASE_KEEPOUT = EnvConfig.base_keepout  # the env's default: keep-out radius = min(radius + 1.0, start distance)
PARALLEL_MIN_EPISODES = 1000
MAX_WORKERS = 8

# ----------------------------------------------------------------------------------------------------------
# The env engine: any policy on the vector env
# ----------------------------------------------------------------------------------------------------------


@dataclass
class EvaluationRun:
    results: EpisodeResults
    wall_seconds: float
    env_steps: int
    infeasible_draws: int  # rejected draws before the evaluated episodes (strict protocol's filter)


def run_episodes(
    predict: Any,
    n_episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    n_envs: int = 64,
    row_window: tuple[int, int] | None = None,
) -> EvaluationRun:
    """Run ``n_episodes`` episodes of ``RedundantAvoid-v0`` (built with ``env_kwargs``) under ``predict`` (a batched
    function, or a :class:`~agents.policies.registry.ResolvedPolicy`, built here for the env).
    ``row_window``: these sub-envs are rows ``(first, of total)`` of a parallel run's batch (told to the policy
    built here, see :mod:`agents.evaluation.parallel`).

    Returns per-episode results ordered by (sub-env, episode), with the strict protocol's metrics: success is
    reaching the goal with no collision before; ``steps_to_goal`` is -1 for episodes that did not reach it;
    ``smoothness`` is the RMS change of the applied joint velocity (rad per step) between steps.
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    n_envs = int(min(n_envs, n_episodes))
    # SAME_STEP: an ended sub-env's last step is in final_info, read in the same pass.
    venv = RedundantAvoidVectorEnv(num_envs=n_envs, autoreset_mode=AutoresetMode.SAME_STEP, **(env_kwargs or {}))
    settings = venv.settings
    if row_window is not None:
        from agents.policies.registry import ROW_WINDOW_ATTRIBUTE

        setattr(venv, ROW_WINDOW_ATTRIBUTE, tuple(row_window))
    if hasattr(predict, "build"):
        try:
            predict = predict.build(venv)
        except Exception:
            venv.close()
            raise
    quota = episode_quota(n_episodes, n_envs)
    offsets = np.concatenate(([0], np.cumsum(quota)[:-1]))
    finished = np.zeros(n_envs, dtype=np.int64)

    success = np.zeros(n_episodes, dtype=bool)
    collided = np.zeros(n_episodes, dtype=bool)
    reached = np.zeros(n_episodes, dtype=bool)
    min_clearance = np.full(n_episodes, np.inf)
    steps_to_goal = np.full(n_episodes, -1, dtype=np.int64)
    path_length = np.zeros(n_episodes)
    smoothness = np.zeros(n_episodes)
    final_distance = np.zeros(n_episodes)

    steps = np.zeros(n_envs, dtype=np.int64)
    change_sq = np.zeros(n_envs)
    previous = np.zeros((n_envs, settings.arm.n_joints))
    env_steps = 0
    start = time.perf_counter()
    observation, reset_info = venv.reset(seed=seed)
    # A stateful policy (e.g. one that plans at reset) learns which sub-envs start a new episode.
    episode_start = getattr(predict, "episode_start", None)
    if episode_start is not None:
        episode_start(np.ones(n_envs, dtype=bool))
    pending_rejected = np.asarray(reset_info["infeasible_draws"], dtype=np.int64).copy()
    infeasible_draws = 0
    while np.any(finished < quota):
        action = np.asarray(predict(observation), dtype=np.float32).reshape(n_envs, -1)
        clipped = np.clip(action, -1.0, 1.0)
        if settings.action_mode in END_EFFECTOR_MODES:  # the joint command it resolves to, before the step moves on
            ee_command = venv.task.end_effector_command(clipped)
        observation, _, terminated, truncated, info = venv.step(action)
        env_steps += n_envs
        if settings.action_mode in END_EFFECTOR_MODES:
            command = ee_command
        elif settings.action_mode == "residual":
            command = np.clip(step_values(info, "controller_action") + settings.residual_scale * clipped, -1.0, 1.0)
        else:
            command = clipped
        velocity = settings.max_joint_speed * command
        steps += 1
        change_sq += np.where(steps > 1, np.sum((velocity - previous) ** 2, axis=-1), 0.0)
        previous = velocity
        done = terminated | truncated
        if episode_start is not None and np.any(done):
            episode_start(np.asarray(done, dtype=bool))  # same-step autoreset: ``observation`` starts them
        for i in np.flatnonzero(done):
            if finished[i] < quota[i]:
                e = offsets[i] + finished[i]
                final = info["final_info"]
                success[e] = final["is_success"][i]
                collided[e] = final["collided"][i]
                reached[e] = final["goal_reached"][i]
                min_clearance[e] = final["episode_min_clearance"][i]
                steps_to_goal[e] = steps[i] if final["goal_reached"][i] else -1
                path_length[e] = final["path_length"][i]
                smoothness[e] = np.sqrt(change_sq[i] / max(steps[i] - 1, 1) / settings.arm.n_joints)
                final_distance[e] = final["goal_distance"][i]
                infeasible_draws += int(pending_rejected[i])
                finished[i] += 1
            pending_rejected[i] = info["infeasible_draws"][i]
            steps[i] = 0
            change_sq[i] = 0.0
            previous[i] = 0.0
    wall = time.perf_counter() - start
    venv.close()
    results = EpisodeResults(success, collided, reached, min_clearance, steps_to_goal, path_length, smoothness,
                             final_distance)
    return EvaluationRun(results, wall, env_steps, infeasible_draws)


# ----------------------------------------------------------------------------------------------------------
# Rollouts (parallel over contiguous chunks of the batch)
# ----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RolloutJob:
    """Everything a worker process needs to run one chunk (picklable)."""

    protocol: str  # "report" or "strict"
    link_lengths: tuple[float, ...]
    config: ControllerConfig
    instances: Instance
    frames: int
    base_keepout: np.ndarray | float = 0.0


def _run_job(job: RolloutJob) -> EpisodeResults:
    arm = PlanarArm(job.link_lengths)
    controller = NullSpaceController(arm, job.config)
    if job.protocol == "report":
        return rollout_report(arm, controller, job.instances, frames=job.frames)
    return rollout_strict(arm, controller, job.instances, frames=job.frames, base_keepout=job.base_keepout)


def _slice_instance(instance: Instance, rows: slice) -> Instance:
    return Instance(instance.q0[rows], instance.goal[rows], instance.centers[rows], instance.velocities[rows],
                    instance.radii[rows], name=instance.name)


def concatenate_results(results: Sequence[EpisodeResults]) -> EpisodeResults:
    if len(results) == 1:
        return results[0]
    names = EpisodeResults.__dataclass_fields__
    return EpisodeResults(**{name: np.concatenate([getattr(r, name) for r in results]) for name in names})


def default_workers(n_episodes: int) -> int:
    if n_episodes < PARALLEL_MIN_EPISODES:
        return 1
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, MAX_WORKERS))


def run_rollout(job: RolloutJob, workers: int) -> EpisodeResults:
    """``job`` split into ``workers`` contiguous chunks run in worker processes; results in episode order."""
    n = job.instances.q0.shape[0]
    workers = max(1, min(workers, n))
    if workers == 1:
        return _run_job(job)
    bounds = np.linspace(0, n, workers + 1).astype(int)
    keepout = np.asarray(job.base_keepout, dtype=np.float64)
    jobs = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        rows = slice(int(lo), int(hi))
        jobs.append(RolloutJob(job.protocol, job.link_lengths, job.config, _slice_instance(job.instances, rows),
                               job.frames, keepout[rows] if keepout.ndim else job.base_keepout))
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else None
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method)) as pool:
        return concatenate_results(list(pool.map(_run_job, jobs)))


# ----------------------------------------------------------------------------------------------------------
# Instances
# ----------------------------------------------------------------------------------------------------------


def stack_instances(instances: Sequence[Instance], name: str) -> Instance:
    return Instance(
        np.stack([i.q0 for i in instances]),
        np.stack([i.goal for i in instances]),
        np.stack([i.centers for i in instances]),
        np.stack([i.velocities for i in instances]),
        np.stack([i.radii for i in instances]),
        name=name,
    )


def base_keepout(instance: Instance, margin: float = BASE_KEEPOUT) -> np.ndarray:
    """The env's keep-out rule per obstacle (:func:`~redundant_avoid_env.obstacles.keepout_radii`), ``(E, K)``."""
    return keepout_radii(instance.centers, instance.radii, margin)


def sample_strict(rng: np.random.Generator, arm: PlanarArm, sampling: StrictSampling,
                  n_episodes: int) -> tuple[Instance, int]:
    """``n_episodes`` feasible strict instances drawn one by one, stacked, and the number of rejected draws."""
    accepted = []
    rejected = 0
    for _ in range(n_episodes):
        instance, n_rejected = sample_strict_instance(rng, arm, sampling)
        accepted.append(instance)
        rejected += n_rejected
    return stack_instances(accepted, "random-strict"), rejected
