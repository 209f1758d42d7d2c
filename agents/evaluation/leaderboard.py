"""The leaderboard: every policy on every difficulty level, on the same seeded held-out episodes
(``scripts/leaderboard.py`` is its command line, :func:`leaderboard_main`).

Each cell is ``evaluate(policy, episodes, seed, env_id=level)`` (sub-env ``i`` seeded ``seed + i``: every policy
meets the same episodes), with the policy's ``predict`` timed per sub-env step it answered (each process's first
call, which loads compiled code, is warm-up and not counted). ``--workers`` processes run the cells side by side,
or, when there are fewer cells than workers (one slow planner cell), each cell's episodes
(``evaluate(workers=...)``, which gives the serial run's episodes): either way no core idles. A model folder whose
``config.json`` names a level other than level 0 runs there only.
The README ("Leaderboard") has the command and the table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from agents.evaluation.harness import evaluate
from agents.policies.registry import resolve_policy
from redundant_avoid_env import LEVEL_IDS, LEVELS

# The checkout's root, where models/ lives (a model folder is looked up relative to the working directory first).
ROOT = Path(__file__).resolve().parents[2]
BASE_POLICIES = ("random", "baseline", "look_ahead_filter", "shield", "planner", "models/residual_ppo",
                 "models/direct_ppo")


def model_level(spec: str) -> str | None:
    """The level a model folder was trained for (its ``config.json`` ``env_id``), ``None`` for a named policy."""
    config = Path(spec) / "config.json"
    if not config.is_file():
        config = ROOT / spec / "config.json"
    if not config.is_file():
        return None
    return json.loads(config.read_text()).get("env_id", "RedundantAvoid-v0")


def level_models() -> list[str]:
    """Every model folder under ``models/`` trained for a level other than level 0."""
    found = []
    for config in sorted((ROOT / "models").glob("*/config.json")):
        env_id = json.loads(config.read_text()).get("env_id")
        if env_id in LEVELS and LEVELS[env_id].level > 0:
            found.append(f"models/{config.parent.name}")
    return found


def default_policies() -> list[str]:
    return [*BASE_POLICIES, *(m for m in level_models() if m not in BASE_POLICIES)]


def skip_reason(env_id: str, spec: str) -> str | None:
    """Why ``spec`` does not run on ``env_id``: a model trained for another level (level 0 models run everywhere
    their observation fits)."""
    trained_for = model_level(spec)
    if trained_for in LEVELS and LEVELS[trained_for].level > 0 and trained_for != env_id:
        return f"trained for level {LEVELS[trained_for].level} ({trained_for}): runs there only"
    return None


def run_cell(job: tuple[str, str, int, int, int] | tuple[str, str, int, int, int, int]) -> dict:
    """One (level, policy) cell: the evaluation record plus the policy's predict time per sub-env step. A sixth
    entry of ``job`` splits the cell's episodes over that many processes."""
    env_id, spec, episodes, seed, n_envs = job[:5]
    workers = int(job[5]) if len(job) > 5 else 1
    reason = skip_reason(env_id, spec)
    if reason is not None:
        return {"env_id": env_id, "policy": spec, "error": reason}
    # Shared counters, so that the forked workers of a split cell add their predict time to this one; the lock
    # is taken after the clock stops, so it is not counted.
    seconds, rows = multiprocessing.Value("d", 0.0), multiprocessing.Value("q", 0)
    resolved = resolve_policy(spec, seed)

    def timed_builder(env, policy_seed):
        predict = resolved.builder(env, policy_seed)

        warm = {"done": False}  # per process (a forked worker gets its own copy)

        def timed(observation):
            start = time.perf_counter()
            action = predict(observation)
            elapsed = time.perf_counter() - start
            if not warm["done"]:  # the first call loads compiled code from the cache: warm-up, not counted
                warm["done"] = True
                return action
            with seconds.get_lock():
                seconds.value += elapsed
            with rows.get_lock():
                rows.value += int(np.asarray(observation).shape[0])
            return action

        if hasattr(predict, "episode_start"):  # stateful policies (the planner) keep their hook
            timed.episode_start = predict.episode_start  # type: ignore[attr-defined]
        return timed

    policy = dataclasses.replace(resolved, builder=timed_builder)
    try:
        record = evaluate(policy, episodes, seed, env_id=env_id, n_envs=n_envs, workers=workers).record
    except ValueError as error:  # e.g. a model trained for another observation size
        text = str(error)
        if "observations of size" in text:
            trained = model_level(spec) or "RedundantAvoid-v0"
            text = (f"observation of another size: trained on level {LEVELS[trained].level} "
                    f"with {resolved.env_kwargs.get('n_obstacles', 1)} obstacle slot(s)")
        return {"env_id": env_id, "policy": spec, "error": text}
    return {"env_id": env_id, "policy": spec, "record": record,
            "policy_seconds_per_step": seconds.value / max(rows.value, 1)}


def merge_cells(old: list[dict], new: list[dict]) -> list[dict]:
    """``old`` with each cell of the same (level, policy) replaced by ``new``'s; ``new``'s other cells join
    their level's cells; levels in :data:`LEVEL_IDS` order, each level's cells in their first order."""
    fresh = {(c["env_id"], c["policy"]): c for c in new}
    merged = [fresh.pop((c["env_id"], c["policy"]), c) for c in old]
    merged += [c for c in new if (c["env_id"], c["policy"]) in fresh]
    rank = {env_id: i for i, env_id in enumerate(LEVEL_IDS)}
    return sorted(merged, key=lambda c: rank.get(c["env_id"], len(rank)))  # stable: the order within a level stays


def table(cells: list[dict]) -> str:
    lines = ["| level | policy | success | 95 % CI | collisions | 95 % CI | mean steps to goal | policy µs / step |",
             "|---|---|---|---|---|---|---|---|"]
    for c in cells:
        level = LEVELS[c["env_id"]].level
        name = Path(c["policy"]).name
        if "error" in c:
            lines.append(f"| {level} | {name} | n/a | | n/a | | | ({c['error']}) |")
            continue
        r = c["record"]
        s_lo, s_hi = r["success_rate_ci95"]
        c_lo, c_hi = r["collision_rate_ci95"]
        steps = r.get("mean_steps_to_goal")
        steps_text = f"{steps:.1f}" if isinstance(steps, (int, float)) and np.isfinite(steps) else "–"
        lines.append(f"| {level} | {name} | {100 * r['success_rate']:.1f} % | [{100 * s_lo:.1f}, {100 * s_hi:.1f}] "
                     f"| {100 * r['collision_rate']:.1f} % | [{100 * c_lo:.1f}, {100 * c_hi:.1f}] | {steps_text} "
                     f"| {1e6 * c['policy_seconds_per_step']:.1f} |")
    return "\n".join(lines)


def leaderboard_main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """The command line of ``scripts/leaderboard.py``."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=90000)
    parser.add_argument("--n-envs", type=int, default=50)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--levels", nargs="+", default=list(LEVEL_IDS), choices=LEVEL_IDS)
    parser.add_argument("--policies", nargs="+", default=None,
                        help="policy names or model folders (default: the named policies, models/residual_ppo, "
                             "models/direct_ppo and every models/* folder trained for level 1 or 2)")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--update", action="store_true",
                        help="with --json: keep the file's other cells, replacing those run here (same level and "
                             "policy), e.g. to add a level's cells without rerunning the others")
    parser.add_argument("--png", type=Path, default=None, help="one comparison figure per level: <stem>_level<k>.png")
    args = parser.parse_args(argv)
    if args.policies is None:
        args.policies = default_policies()
    jobs = [(level, policy, args.episodes, args.seed, args.n_envs) for level in args.levels for policy in args.policies]
    # The planner's cells are the slow ones: start them first so the pool stays busy.
    order = sorted(range(len(jobs)), key=lambda i: jobs[i][1] != "planner")
    started = time.perf_counter()
    if args.workers <= 1:
        done = {i: run_cell(jobs[i]) for i in order}
    elif len(jobs) < args.workers:  # too few cells to fill the workers: each cell splits its episodes instead
        done = {i: run_cell((*jobs[i], args.workers)) for i in order}
    else:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            done = dict(zip(order, pool.map(run_cell, [jobs[i] for i in order]), strict=True))
    cells = [done[i] for i in range(len(jobs))]
    if args.update:
        if args.json is None:
            parser.error("--update needs --json (the leaderboard file to update)")
        cells = merge_cells(json.loads(args.json.read_text()) if args.json.is_file() else [], cells)
    print(f"{args.episodes} episodes per cell, seed {args.seed}, {args.n_envs} sub-envs, {args.workers} workers, "
          f"{time.perf_counter() - started:.0f} s\n")
    print(table(cells))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(cells, indent=1, default=float))
    if args.png is not None:
        from agents.evaluation.reports import bar_chart

        for level in args.levels:
            rows = {c["policy"]: c["record"] for c in cells if c["env_id"] == level and "record" in c}
            path = args.png.with_name(f"{args.png.stem}_level{LEVELS[level].level}{args.png.suffix}")
            bar_chart(rows, path, f"level {LEVELS[level].level} ({level}): {args.episodes} episodes, seed {args.seed}")
    return 0

