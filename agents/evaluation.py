"""One evaluation harness for every policy: the same seeded episodes, the batched vector env, the same metrics.

Episodes are identified by (sub-env ``i``, episode ``j`` of that sub-env). Sub-env ``i`` is seeded ``seed + i`` and
draws its episodes from its own generator at each reset, independently of what the policy does; so every policy
is evaluated on exactly the same goals, starts and obstacle motions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from redundant_avoid_env.evaluation import EpisodeResults
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

#: ``predict(observations (N, obs_dim)) -> actions (N, n)``.
PredictFn = Callable[[NDArray[np.float32]], NDArray[np.float32]]


@dataclass
class EvaluationRun:
    results: EpisodeResults
    wall_seconds: float
    env_steps: int
    infeasible_draws: int  # rejected draws before the evaluated episodes (strict protocol's filter)


def episode_quota(n_episodes: int, n_envs: int) -> NDArray[np.int64]:
    """How many episodes each sub-env runs: as even as possible, the first ones taking the remainder."""
    quota = np.full(n_envs, n_episodes // n_envs, dtype=np.int64)
    quota[: n_episodes % n_envs] += 1
    return quota


def run_episodes(
    predict: PredictFn,
    n_episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    n_envs: int = 64,
) -> EvaluationRun:
    """Run ``n_episodes`` episodes of ``RedundantAvoid-v0`` (built with ``env_kwargs``) under ``predict``.

    Returns per-episode results ordered by (sub-env, episode), with the strict protocol's metrics: success is
    reaching the goal with no collision before; ``steps_to_goal`` is -1 for episodes that did not reach it;
    ``smoothness`` is the RMS change of the applied joint velocity (rad per step) between steps.
    """
    import time

    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    n_envs = int(min(n_envs, n_episodes))
    venv = RedundantAvoidVectorEnv(num_envs=n_envs, autoreset_mode="SameStep", **(env_kwargs or {}))  # final_info
    settings = venv.settings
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
    pending_rejected = np.asarray(reset_info["infeasible_draws"], dtype=np.int64).copy()
    infeasible_draws = 0
    while np.any(finished < quota):
        action = np.asarray(predict(observation), dtype=np.float32).reshape(n_envs, -1)
        observation, _, terminated, truncated, info = venv.step(action)
        env_steps += n_envs
        clipped = np.clip(action, -1.0, 1.0)
        if settings.action_mode == "residual":
            command = np.clip(info["controller_action"] + settings.residual_scale * clipped, -1.0, 1.0)
        else:
            command = clipped
        velocity = settings.max_joint_speed * command
        steps += 1
        change_sq += np.where(steps > 1, np.sum((velocity - previous) ** 2, axis=-1), 0.0)
        previous = velocity
        done = terminated | truncated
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
