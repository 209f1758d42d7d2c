"""Per-step cost of policies against the planner, measured in the same run (agents/evaluation/policy_cost.py).

    python scripts/bench_policies.py --policies baseline look_ahead_filter models/residual_ppo \
        --env-id RedundantAvoidLevel2-v0 --n-envs 50 --batched-steps 100 --single-steps 200

A model folder whose config.json names a level runs on that level (the planner is measured there too).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agents.evaluation.policy_cost import Run, bench_record, bench_repeats, cost_table, ratio_summary, summary_table
from redundant_avoid_env import LEVEL_IDS, validation


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policies", nargs="+", default=["random", "baseline", "look_ahead_filter"],
                        help="policy names or model folders (the planner is always measured, as the reference)")
    parser.add_argument("--env-id", default="RedundantAvoidLevel2-v0", choices=LEVEL_IDS)
    parser.add_argument("--n-envs", type=int, default=50, help="sub-envs of the batched measurement")
    parser.add_argument("--batched-steps", type=int, default=100)
    parser.add_argument("--single-steps", type=int, default=200)
    parser.add_argument("--reference-steps", type=int, nargs=2, default=None, metavar=("BATCHED", "SINGLE"),
                        help="env steps of the planner's measurement (default: the policies')")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=1,
                        help="measure everything this many times and add the median, best and worst ratio (default 1)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    validation.integer_in_range("--repeats", args.repeats, 1)
    print(f"predict wall time per sub-env step (env step not counted); batched: {args.n_envs} sub-envs x "
          f"{args.batched_steps} steps, single: 1 sub-env x {args.single_steps} steps, seed {args.seed}\n")

    def show(index: int, run: Run) -> None:
        print(("" if args.repeats == 1 else f"run {index + 1} of {args.repeats}\n") + cost_table(*run) + "\n")

    runs = bench_repeats(args.policies, args.env_id, args.n_envs, args.batched_steps, args.single_steps, args.seed,
                         tuple(args.reference_steps) if args.reference_steps else None, args.repeats, show)
    if args.repeats > 1:
        print(f"over the {args.repeats} runs (each ratio against that run's planner):\n"
              + summary_table(ratio_summary(runs)))
    record = bench_record(runs)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(record, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
