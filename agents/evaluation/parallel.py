"""The env engine over several processes, with per-episode outcomes identical to the serial run.

:func:`run_episodes_parallel` splits the ``n_envs`` sub-envs of :func:`run_episodes` into ``workers`` contiguous
blocks; the worker of block ``[a, b)`` runs :func:`run_episodes` on ``b − a`` sub-envs seeded from ``seed + a``
with the same episode quotas, so each sub-env meets exactly the episodes it meets in the serial run, and the
results are concatenated in the serial order (sub-env, episode).

A sub-env's trajectory is the serial one when the policy treats each row of its batch on its own (the planner,
the shield, a network's mean action). A policy that draws random numbers for the whole batch at each step (a
sampled model, ``random``, ``shield_noise``) learns its block from the env it is built for
(:data:`agents.policies.registry.ROW_WINDOW_ATTRIBUTE`: ``(first row, rows of the serial batch)``) and draws the
serial batch's numbers, keeping its own rows. The policy object is handed to the workers by ``fork`` (no
pickling); without ``fork`` the run is serial.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

__all__ = ["run_episodes_parallel"]

_POLICY: Any = None  # the policy and the serial runner of the running call, inherited by the forked workers
_RUN: Callable[..., Any] | None = None


def _run_block(job: tuple[int, int, int, int, dict[str, Any] | None, int]) -> Any:
    first, rows, episodes, seed, env_kwargs, total = job
    assert _RUN is not None
    return _RUN(_POLICY, episodes, seed + first, env_kwargs, n_envs=rows, row_window=(first, total))


def run_episodes_parallel(run_episodes: Callable[..., Any], policy: Any, n_episodes: int, seed: int,
                          env_kwargs: dict[str, Any] | None = None, n_envs: int = 64, workers: int = 1) -> Any:
    """``run_episodes(policy, n_episodes, seed, env_kwargs, n_envs)`` (the serial runner,
    :func:`agents.evaluation.harness.run_episodes`, passed in) over ``workers`` processes (see the module
    docstring); the returned run's ``wall_seconds`` is the slowest worker's."""
    from redundant_avoid_env.evaluation import EpisodeResults, episode_quota

    global _POLICY, _RUN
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
    _POLICY, _RUN = policy, run_episodes
    try:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
            runs = list(pool.map(_run_block, jobs))
    finally:
        _POLICY, _RUN = None, None
    results = EpisodeResults(**{name: np.concatenate([getattr(run.results, name) for run in runs])
                                for name in EpisodeResults.__dataclass_fields__})
    return type(runs[0])(results, max(run.wall_seconds for run in runs), sum(run.env_steps for run in runs),
                         sum(run.infeasible_draws for run in runs))
