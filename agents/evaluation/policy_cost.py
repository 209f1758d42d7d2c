"""Per-step cost of policies: the wall time of a policy's own ``predict`` per sub-env step, batched and single.

Each policy acts in its own closed-loop episodes on a vector env of the level (as
:func:`agents.evaluation.harness.evaluate`
builds it: stateful policies such as the planner replan as they go, so their cost averages whole episodes):
**batched**, ``n_envs`` sub-envs answered by one ``predict`` call per step, and **single**, a batch of one. Only
the ``predict`` calls are timed, after a warm-up; every cost is also given as a ratio to the planner's, measured
in the same run (the target of issue 12: a learned policy at ≤ 1/50 of it).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from redundant_avoid_env import validation

__all__ = ["PolicyCost", "Run", "measure_policy_cost", "bench_policies", "bench_record", "bench_repeats", "cost_table",
           "policy_env_id", "ratio_summary", "summary_table"]

#: The reference every ratio is taken against.
REFERENCE = "planner"
#: The target ratio of a learned policy's cost to the planner's.
TARGET_RATIO = 1 / 50


@dataclass(frozen=True)
class PolicyCost:
    """One policy's per-step cost on one level (``error`` set when it cannot act there)."""

    policy: str
    env_id: str
    batched_us: float = float("nan")  # µs of predict per sub-env step, n_envs sub-envs
    single_us: float = float("nan")  # µs of predict per step, one sub-env
    batched_rows: int = 0
    single_steps: int = 0
    n_envs: int = 0
    error: str | None = None


def policy_env_id(spec: str, default: str) -> str:
    """The level a policy runs on: a model folder's ``config.json`` ``env_id`` if it names a registered level,
    else ``default``."""
    import json

    from redundant_avoid_env import LEVELS

    config = Path(spec) / "config.json"
    if config.is_file():
        env_id = json.loads(config.read_text()).get("env_id")
        if env_id in LEVELS:
            return str(env_id)
    return default


def _time_predict(spec: str, env_id: str, n_envs: int, steps: int, seed: int) -> tuple[float, int]:
    """Seconds of predict per sub-env step and the sub-env steps answered, over ``steps`` env steps."""
    from gymnasium.vector import AutoresetMode

    from agents.policies.registry import resolve_policy
    from redundant_avoid_env import LEVELS
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    level = LEVELS[env_id]
    resolved = resolve_policy(spec, seed)
    venv = RedundantAvoidVectorEnv(num_envs=n_envs, autoreset_mode=AutoresetMode.SAME_STEP,
                                   max_episode_steps=level.max_episode_steps,
                                   **{**resolved.env_kwargs, **level.kwargs})
    try:
        # Warm-up on a throw-away instance and one row (lazy imports, numba caches, first BLAS call), so that a
        # one-time cost of seconds is not spread over the timed steps; the timed policy starts fresh.
        observation, _ = venv.reset(seed=seed)
        warm = resolved.build(venv)
        for _ in range(3):
            warm(observation[:1])
        predict = resolved.build(venv)
        episode_start = getattr(predict, "episode_start", None)
        observation, _ = venv.reset(seed=seed)
        if episode_start is not None:
            episode_start(np.ones(n_envs, dtype=bool))
        seconds = 0.0
        for _ in range(steps):
            start = time.perf_counter()
            action = np.asarray(predict(observation), dtype=np.float32).reshape(n_envs, -1)
            seconds += time.perf_counter() - start
            observation, _, terminated, truncated, _ = venv.step(action)
            done = terminated | truncated
            if episode_start is not None and np.any(done):
                episode_start(np.asarray(done, dtype=bool))
    finally:
        venv.close()
    return seconds / (steps * n_envs), steps * n_envs


def measure_policy_cost(spec: str, env_id: str, n_envs: int = 50, batched_steps: int = 100,
                        single_steps: int = 200, seed: int = 0) -> PolicyCost:
    """:class:`PolicyCost` of ``spec`` (a policy name or model folder) on level ``env_id``."""
    for name, value in (("n_envs", n_envs), ("batched_steps", batched_steps), ("single_steps", single_steps)):
        validation.integer_in_range(name, value, 1)
    try:
        batched, rows = _time_predict(spec, env_id, n_envs, batched_steps, seed)
        single, steps = _time_predict(spec, env_id, 1, single_steps, seed)
    except ValueError as error:  # e.g. a model trained for another observation size
        return PolicyCost(spec, env_id, n_envs=n_envs, error=str(error))
    return PolicyCost(spec, env_id, 1e6 * batched, 1e6 * single, rows, steps, n_envs)


def bench_policies(specs: list[str], env_id: str, n_envs: int = 50, batched_steps: int = 100,
                   single_steps: int = 200, seed: int = 0, reference_steps: tuple[int, int] | None = None
                   ) -> tuple[list[PolicyCost], dict[str, PolicyCost]]:
    """Every policy's cost (on its own level: see :func:`policy_env_id`) and the planner's on every level used,
    measured in this run. ``reference_steps``: ``(batched, single)`` env steps for the planner (default the
    policies')."""
    from redundant_avoid_env import LEVELS

    if env_id not in LEVELS:
        raise ValueError(f"env_id must be one of {tuple(LEVELS)}, got {env_id!r}")
    ref_batched, ref_single = reference_steps or (batched_steps, single_steps)
    costs = [measure_policy_cost(spec, policy_env_id(spec, env_id), n_envs, batched_steps, single_steps, seed)
             for spec in specs if spec != REFERENCE]
    references = {level: measure_policy_cost(REFERENCE, level, n_envs, ref_batched, ref_single, seed)
                  for level in sorted({c.env_id for c in costs} | {env_id})}
    return costs, references


Run = tuple[list[PolicyCost], dict[str, PolicyCost]]


def bench_repeats(specs: list[str], env_id: str, n_envs: int = 50, batched_steps: int = 100,
                  single_steps: int = 200, seed: int = 0, reference_steps: tuple[int, int] | None = None,
                  repeats: int = 1, on_run: Callable[[int, Run], None] | None = None) -> list[Run]:
    """:func:`bench_policies` ``repeats`` times (each run measures its own planner); ``on_run(index, run)`` is
    called as each run ends (to print it while the next one runs)."""
    validation.integer_in_range("repeats", repeats, 1)
    runs: list[Run] = []
    for index in range(repeats):
        runs.append(bench_policies(specs, env_id, n_envs, batched_steps, single_steps, seed, reference_steps))
        if on_run is not None:
            on_run(index, runs[-1])
    return runs


def bench_record(runs: list[Run]) -> dict[str, Any]:
    """The JSON record of :func:`bench_repeats`: one run's :func:`as_records`, or every run's and the
    :func:`ratio_summary` of them."""
    if not runs:
        raise ValueError("runs must hold at least one bench_policies run, got none")
    if len(runs) == 1:
        return as_records(*runs[0])
    return {"runs": [as_records(*run) for run in runs], "summary": ratio_summary(runs)}


def cost_table(costs: list[PolicyCost], references: dict[str, PolicyCost]) -> str:
    """Markdown: µs per step batched and single, and the ratio to the planner on the same level."""
    lines = ["| policy | env id | predict µs / step, batched | single | ratio to planner, batched | single | "
             "≤ 1/50 of the planner |", "|---|---|---|---|---|---|---|"]
    for ref in references.values():
        lines.append(f"| {REFERENCE} (reference) | {ref.env_id} | {ref.batched_us:.1f} | {ref.single_us:.1f} | 1 | 1 "
                     "| |")
    for c in costs:
        name = Path(c.policy).name
        if c.error is not None:
            lines.append(f"| {name} | {c.env_id} | n/a | n/a | | | ({c.error.split(';')[0]}) |")
            continue
        ref = references[c.env_id]
        rb, rs = c.batched_us / ref.batched_us, c.single_us / ref.single_us
        met = "yes" if max(rb, rs) <= TARGET_RATIO else "no"
        lines.append(f"| {name} | {c.env_id} | {c.batched_us:.1f} | {c.single_us:.1f} | {_ratio(rb)} | "
                     f"{_ratio(rs)} | {met} |")
    return "\n".join(lines)


def ratio_summary(runs: list[Run]) -> dict[str, dict[str, Any]]:
    """Per policy, over repeated :func:`bench_policies` runs (each ratio against the planner of its own run): the
    median, best (lowest) and worst (highest) ratio, batched and single. On a shared or virtual machine the
    planner's own cost moves by tens of percent between runs, so one run's ratio is not a measurement."""
    ratios: dict[str, dict[str, Any]] = {}
    for costs, references in runs:
        for c in costs:
            if c.error is not None:
                continue
            ref = references[c.env_id]
            entry = ratios.setdefault(c.policy, {"env_id": c.env_id, "batched": [], "single": []})
            entry["batched"].append(c.batched_us / ref.batched_us)
            entry["single"].append(c.single_us / ref.single_us)
    return {policy: {"env_id": entry["env_id"], "runs": len(entry["batched"]),
                     **{f"{kind}_{stat}": float(reduce(entry[kind]))
                        for kind in ("batched", "single")
                        for stat, reduce in (("median", np.median), ("best", np.min), ("worst", np.max))}}
            for policy, entry in ratios.items()}


def summary_table(summary: dict[str, dict[str, Any]]) -> str:
    """Markdown of :func:`ratio_summary`."""
    lines = ["| policy | env id | runs | ratio to planner, batched: median (best, worst) | single: median (best, "
             "worst) |", "|---|---|---|---|---|"]
    for policy, s in summary.items():
        lines.append(f"| {Path(policy).name} | {s['env_id']} | {s['runs']} | {_ratio(s['batched_median'])} "
                     f"({_ratio(s['batched_best'])}, {_ratio(s['batched_worst'])}) | {_ratio(s['single_median'])} "
                     f"({_ratio(s['single_best'])}, {_ratio(s['single_worst'])}) |")
    return "\n".join(lines)


def _ratio(ratio: float) -> str:
    return f"1/{1 / ratio:.0f}" if ratio > 0 else "0"


def as_records(costs: list[PolicyCost], references: dict[str, PolicyCost]) -> dict[str, Any]:
    return {"reference": {k: asdict(v) for k, v in references.items()}, "policies": [asdict(c) for c in costs]}
