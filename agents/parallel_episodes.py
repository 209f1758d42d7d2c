"""The env engine over several processes, with per-episode outcomes identical to the serial run.

:func:`run_episodes_parallel` splits the ``n_envs`` sub-envs of :func:`run_episodes` into ``workers`` contiguous
blocks; the worker of block ``[a, b)`` runs :func:`run_episodes` on ``b − a`` sub-envs seeded from ``seed + a``
with the same episode quotas, so each sub-env meets exactly the episodes it meets in the serial run, and the
results are concatenated in the serial order (sub-env, episode).

A sub-env's trajectory is the serial one when the policy treats each row of its batch on its own (the planner,
the shield, a network's mean action). A policy that draws random numbers for the whole batch at each step (a
sampled model, ``random``, ``shield_noise``) learns its block from the env it is built for
(:data:`ROW_WINDOW_ATTRIBUTE`: ``(first row, rows of the serial batch)``) and draws the serial batch's numbers,
keeping its own rows. The policy object is handed to the workers by ``fork`` (no pickling).
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

__all__ = ["ROW_WINDOW_ATTRIBUTE", "row_window", "run_episodes_parallel"]

#: The attribute of a worker's vector env that tells a policy built for it which rows of the serial batch it has.
ROW_WINDOW_ATTRIBUTE = "policy_row_window"

_POLICY: Any = None  # the policy of the running parallel call, inherited by the forked workers


def row_window(env: Any) -> tuple[int, int] | None:
    """``(first row, serial batch size)`` of a worker's env, or ``None`` (the env is the whole batch)."""
    window = getattr(env, ROW_WINDOW_ATTRIBUTE, None)
    return None if window is None else (int(window[0]), int(window[1]))


def _run_block(job: tuple[int, int, int, int, dict[str, Any] | None, int]) -> Any:
    from agents.evaluation import run_episodes

    first, rows, episodes, seed, env_kwargs, total = job
    return run_episodes(_POLICY, episodes, seed + first, env_kwargs, n_envs=rows, row_window=(first, total))


def run_episodes_parallel(policy: Any, n_episodes: int, seed: int, env_kwargs: dict[str, Any] | None = None,
                          n_envs: int = 64, workers: int = 1) -> Any:
    """:func:`agents.evaluation.run_episodes` over ``workers`` processes (see the module docstring); the
    :class:`~agents.evaluation.EvaluationRun`'s ``wall_seconds`` is the slowest worker's."""
    from agents.evaluation import EvaluationRun, concatenate_results, run_episodes
    from redundant_avoid_env.evaluation import episode_quota

    global _POLICY
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    n_envs = int(min(n_envs, n_episodes))
    workers = int(max(1, min(workers, n_envs)))
    if workers == 1 or "fork" not in multiprocessing.get_all_start_methods():
        return run_episodes(policy, n_episodes, seed, env_kwargs, n_envs)
    quota = episode_quota(n_episodes, n_envs)
    bounds = np.linspace(0, n_envs, workers + 1).astype(int)
    jobs = [(int(a), int(b - a), int(quota[a:b].sum()), int(seed), env_kwargs, n_envs)
            for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    _POLICY = policy
    try:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
            runs = list(pool.map(_run_block, jobs))
    finally:
        _POLICY = None
    return EvaluationRun(concatenate_results([run.results for run in runs]), max(run.wall_seconds for run in runs),
                         sum(run.env_steps for run in runs), sum(run.infeasible_draws for run in runs))
