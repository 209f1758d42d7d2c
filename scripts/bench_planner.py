"""Benchmark and results table of the factor-graph planner.

    python scripts/bench_planner.py timing --instances 200            # planning time per plan (median, p95)
    python scripts/bench_planner.py table --episodes 300 --workers 2  # baseline / look_ahead_filter / planner
    python scripts/bench_planner.py certify --episodes 300 --workers 2  # the feasibility oracle, same episodes

``timing`` plans seeded ``trap`` instances (static and moving) from scratch, as the policy does at each reset, and
prints the median and 95th percentile of the wall time per plan for each horizon, with the same planner run on
plain-Python callbacks (the numba functions' ``py_func``) as the reference measured in the same run.
``table`` runs every policy on the same seeded held-out episodes of ``trap``, ``trap_moving`` and the default
``random`` protocol through :func:`agents.evaluation.harness.run_episodes`, and prints success and collisions with
Wilson
95 % intervals (Markdown; ``--json`` writes the counts).

A front end of :mod:`agents.evaluation.benchmarks` (``planner_timing_lines``, ``planner_table``, ``certify_lines``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agents.evaluation.benchmarks import (
    PLANNER_POLICIES,
    PLANNER_PROTOCOLS,
    certify_lines,
    planner_table,
    planner_timing_lines,
)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("timing", help="planning time per plan")
    t.add_argument("--instances", type=int, default=200, help="seeded trap instances, static and moving each")
    t.add_argument("--seed", type=int, default=12345, help="seed of the instances")
    t.add_argument("--horizons", type=int, nargs="+", default=[30, 40], help="intervals T (T + 1 states)")
    t.add_argument("--reference-instances", type=int, default=20,
                   help="instances planned again on plain-Python callbacks (the reference)")
    r = sub.add_parser("table", help="results table over policies and protocols")
    r.add_argument("--episodes", type=int, default=300, help="episodes per protocol")
    r.add_argument("--seed", type=int, default=20_000, help="held-out seed of run_episodes")
    r.add_argument("--workers", type=int, default=2, help="worker processes")
    r.add_argument("--policies", nargs="+", default=list(PLANNER_POLICIES), choices=PLANNER_POLICIES,
                   help="the policies (default: all)")
    r.add_argument("--protocols", nargs="+", default=list(PLANNER_PROTOCOLS), choices=PLANNER_PROTOCOLS,
                   help="the protocols (default: all)")
    r.add_argument("--json", type=Path, default=None, help="write the counts to this JSON file")
    c = sub.add_parser("certify", help="the feasibility oracle on the table's episodes")
    c.add_argument("--episodes", type=int, default=300, help="episodes per protocol")
    c.add_argument("--seed", type=int, default=20_000, help="held-out seed of run_episodes (the table's)")
    c.add_argument("--workers", type=int, default=2, help="worker processes of the oracle")
    c.add_argument("--protocols", nargs="+", default=["trap", "trap_moving", "random", "random_report"],
                   choices=[*PLANNER_PROTOCOLS, "random_report"], help="the protocols (default: all)")
    args = parser.parse_args(argv)
    if args.command == "timing":
        lines = planner_timing_lines(args.instances, args.seed, args.horizons, args.reference_instances)
    elif args.command == "table":
        lines, rows = planner_table(args.episodes, args.seed, args.policies, args.protocols, args.workers)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=2))
    else:
        lines = certify_lines(args.episodes, args.seed, args.protocols, args.workers)
    for line in lines:
        print(line, flush=True)


if __name__ == "__main__":
    main()
