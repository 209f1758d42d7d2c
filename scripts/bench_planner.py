"""Benchmark and results table of the factor-graph planner.

    python scripts/bench_planner.py timing --instances 200            # planning time per plan (median, p95)
    python scripts/bench_planner.py table --episodes 300 --workers 2  # baseline / look_ahead_filter / planner
    python scripts/bench_planner.py certify --episodes 300 --workers 2  # the feasibility oracle, same episodes

``timing`` plans seeded ``trap`` instances (static and moving) from scratch, as the policy does at each reset, and
prints the median and 95th percentile of the wall time per plan for each horizon, with the same planner run on
plain-Python callbacks (the numba functions' ``py_func``) as the reference measured in the same run.
``table`` runs every policy on the same seeded held-out episodes of ``trap``, ``trap_moving`` and the default
``random`` protocol through :func:`agents.evaluation.run_episodes`, and prints success and collisions with Wilson
95 % intervals (Markdown; ``--json`` writes the counts).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from redundant_avoid_env import planning  # noqa: E402
from redundant_avoid_env.arm import PlanarArm  # noqa: E402
from redundant_avoid_env.scenarios import TrapSampling, sample_trap_instance  # noqa: E402

POLICIES = ("baseline", "look_ahead_filter", "planner")
PROTOCOLS = ("trap", "trap_moving", "random")


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def trap_instances(n: int, seed: int, moving: bool) -> list:
    rng = np.random.default_rng(seed)
    sampling = TrapSampling(speed_range=(0.05, 0.2) if moving else (0.0, 0.0))
    return [sample_trap_instance(rng, PlanarArm(), sampling)[0] for _ in range(n)]


def _time_plans(instances: list, config: planning.PlannerConfig) -> tuple[np.ndarray, int]:
    times, feasible = [], 0
    for inst in instances:
        plan = planning.plan_instance(inst, config)
        times.append(plan.solve_time)
        feasible += plan.feasible
    return np.array(times), feasible


def _python_callbacks() -> dict:
    """Swap the compiled factor functions for their plain-Python originals; returns what to restore."""
    names = ("_positions", "_interval_error", "_goal_error", "_ik")
    saved = {name: getattr(planning, name) for name in names}
    for name in names:
        setattr(planning, name, saved[name].py_func)
    return saved


def timing(args: argparse.Namespace) -> None:
    planning.plan_instance(trap_instances(1, 999, False)[0])  # compile (numba cache) outside the timing
    print(f"planning time per plan, {args.instances} seeded trap instances each (seed {args.seed}), this machine")
    print("| instances | T (states) | median ms | p95 ms | max ms | feasible |")
    print("|---|---|---|---|---|---|")
    for moving in (False, True):
        instances = trap_instances(args.instances, args.seed, moving)
        for n_intervals in args.horizons:
            config = planning.PlannerConfig(n_intervals=n_intervals)
            times, feasible = _time_plans(instances, config)
            label = "moving" if moving else "static"
            print(f"| {label} | {n_intervals + 1} | {1000 * np.median(times):.1f} | "
                  f"{1000 * np.percentile(times, 95):.1f} | {1000 * times.max():.1f} | "
                  f"{feasible}/{len(instances)} |", flush=True)
    # Reference in the same run: identical planner, plain-Python callbacks, on the first instances.
    n_ref = min(args.reference_instances, args.instances)
    instances = trap_instances(n_ref, args.seed, False)
    config = planning.PlannerConfig(n_intervals=args.horizons[0])
    compiled, _ = _time_plans(instances, config)
    saved = _python_callbacks()
    try:
        python, _ = _time_plans(instances, config)
    finally:
        for name, value in saved.items():
            setattr(planning, name, value)
    print(f"\nreference, first {n_ref} static instances, T = {args.horizons[0] + 1}: plain-Python callbacks median "
          f"{1000 * np.median(python):.1f} ms vs compiled {1000 * np.median(compiled):.1f} ms "
          f"(x{np.median(python) / np.median(compiled):.1f})")


def _evaluate(job: tuple[str, str, int, int]) -> dict:
    policy_name, protocol, episodes, seed = job
    from agents.evaluation import run_episodes

    if policy_name == "planner":
        from agents.planner import make_planner_policy

        predict, env_kwargs = make_planner_policy(seed=0)
    else:
        from agents.policies import resolve_policy

        resolved = resolve_policy(policy_name)
        predict, env_kwargs = resolved.predict, resolved.env_kwargs
    start = time.perf_counter()
    run = run_episodes(predict, episodes, seed=seed, env_kwargs={**env_kwargs, "scenario": protocol}, n_envs=32)
    r = run.results
    reached = r.steps_to_goal[r.steps_to_goal >= 0]
    return {"policy": policy_name, "protocol": protocol, "episodes": int(r.episodes),
            "success": int(r.success.sum()), "collided": int(r.collided.sum()),
            "median_steps_to_goal": float(np.median(reached)) if reached.size else None,
            "wall_seconds": time.perf_counter() - start}


def table(args: argparse.Namespace) -> None:
    jobs = [(p, proto, args.episodes, args.seed) for proto in args.protocols for p in args.policies]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(_evaluate, jobs))
    print(f"{args.episodes} seeded episodes per protocol (run_episodes seed {args.seed}); Wilson 95 % intervals")
    print("| protocol | policy | success | 95 % CI | collisions | 95 % CI | median steps | wall s |")
    print("|---|---|---|---|---|---|---|---|")
    for row in rows:
        n = row["episodes"]
        s_lo, s_hi = wilson(row["success"], n)
        c_lo, c_hi = wilson(row["collided"], n)
        steps = row["median_steps_to_goal"]
        print(f"| {row['protocol']} | {row['policy']} | {100 * row['success'] / n:.1f} % | "
              f"[{100 * s_lo:.1f}, {100 * s_hi:.1f}] | {100 * row['collided'] / n:.1f} % | "
              f"[{100 * c_lo:.1f}, {100 * c_hi:.1f}] | {steps if steps is not None else '-'} | "
              f"{row['wall_seconds']:.0f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


def certify_cmd(args: argparse.Namespace) -> None:
    """The oracle on the table's episodes: certified share, and the baseline's success raw and over certified."""
    from agents.evaluation import run_episodes
    from agents.planner import certify_episodes, success_over_certified
    from agents.policies import resolve_policy

    baseline = resolve_policy("baseline")
    print(f"feasibility oracle (CERTIFY_CONFIG) on {args.episodes} episodes per protocol, run_episodes seed "
          f"{args.seed}, n_envs 32")
    print("| protocol | certified solvable | 95 % CI | baseline success | baseline over certified | oracle s |")
    print("|---|---|---|---|---|---|")
    for protocol in args.protocols:
        kwargs = {"scenario": protocol}
        start = time.perf_counter()
        plans = certify_episodes(args.episodes, args.seed, kwargs, n_envs=32, workers=args.workers)
        wall = time.perf_counter() - start
        run = run_episodes(baseline.predict, args.episodes, args.seed, {**baseline.env_kwargs, **kwargs}, n_envs=32)
        summary = success_over_certified(run.results.success, plans)
        lo, hi = wilson(summary["certified"], summary["episodes"])
        print(f"| {protocol} | {summary['certified']}/{summary['episodes']} ({100 * summary['certified_rate']:.1f} %) "
              f"| [{100 * lo:.1f}, {100 * hi:.1f}] | {100 * summary['success_rate']:.1f} % | "
              f"{100 * summary['success_over_certified']:.1f} % | {wall:.0f} |", flush=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("timing", help="planning time per plan")
    t.add_argument("--instances", type=int, default=200)
    t.add_argument("--seed", type=int, default=12345)
    t.add_argument("--horizons", type=int, nargs="+", default=[30, 40], help="intervals T (T + 1 states)")
    t.add_argument("--reference-instances", type=int, default=20)
    r = sub.add_parser("table", help="results table over policies and protocols")
    r.add_argument("--episodes", type=int, default=300)
    r.add_argument("--seed", type=int, default=20_000, help="held-out seed of run_episodes")
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    r.add_argument("--protocols", nargs="+", default=list(PROTOCOLS), choices=PROTOCOLS)
    r.add_argument("--json", type=Path, default=None)
    c = sub.add_parser("certify", help="the feasibility oracle on the table's episodes")
    c.add_argument("--episodes", type=int, default=300)
    c.add_argument("--seed", type=int, default=20_000, help="held-out seed of run_episodes (the table's)")
    c.add_argument("--workers", type=int, default=2)
    c.add_argument("--protocols", nargs="+", default=["trap", "trap_moving", "random", "random_report"],
                   choices=[*PROTOCOLS, "random_report"])
    args = parser.parse_args(argv)
    {"timing": timing, "table": table, "certify": certify_cmd}[args.command](args)


if __name__ == "__main__":
    main()
