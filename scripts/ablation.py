#!/usr/bin/env python
"""Each ControllerConfig switch against the default, on the strict protocol (static and moving obstacles).

    python scripts/ablation.py --episodes 2000 --seed 0 --markdown docs/figures/ablation.md

Every row runs on the env engine of ``scripts/evaluate.py``: all variants meet the same seeded episodes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import evaluate  # noqa: E402  (the sibling script)

VARIANTS: dict[str, list[str]] = {
    "default": [],
    "avoid_task=full (2-D task, the report's)": ["avoid_task=full"],
    "priority=ee_first (eq. 6)": ["priority=ee_first"],
    "unilateral=false (equality task)": ["unilateral=false"],
    "avoid_speed_mode=constant (0.2)": ["avoid_speed_mode=constant"],
    "lambda_mode=constant (alpha 1)": ["lambda_mode=constant"],
    "ee_in_null_space=optimal": ["ee_in_null_space=optimal"],
    "checked_points=every_link": ["checked_points=every_link"],
    "checked_points=joints_and_midpoints": ["checked_points=joints_and_midpoints"],
    "obstacle_feedforward=false": ["obstacle_feedforward=false"],
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--markdown", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    rows: dict[str, dict[str, dict]] = {}
    for label, options in VARIANTS.items():
        rows[label] = {}
        for setting, extra in (("static", []), ("moving", ["--moving"])):
            argv_eval = ["--scenario", "random", "--protocol", "strict", "--episodes", str(args.episodes),
                         "--seed", str(args.seed), *extra]
            for option in options:
                argv_eval += ["--controller-option", option]
            ev_args = evaluate.parse_args(argv_eval)
            record, _ = evaluate.build_outputs(ev_args, evaluate.run_policy(ev_args, evaluate.PlanarArm()))
            rows[label][setting] = record
        print(label, {s: (r["success_rate"], r["collision_rate"]) for s, r in rows[label].items()}, flush=True)
    lines = [
        f"Strict protocol, {args.episodes} episodes per cell, seed {args.seed} "
        "(`python scripts/ablation.py`): success / collision / not reached.",
        "",
        "| controller | static obstacle | moving obstacle (0.05–0.2 per step) |",
        "|---|---|---|",
    ]
    for label, cells in rows.items():
        text = [f"{100 * c['success_rate']:.2f} / {100 * c['collision_rate']:.2f} / {100 * c['not_reached_rate']:.2f} %"
                for c in (cells["static"], cells["moving"])]
        lines.append(f"| {label} | {text[0]} | {text[1]} |")
    table = "\n".join(lines)
    print(table)
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(table + "\n")
    if args.json is not None:
        args.json.write_text(json.dumps(evaluate._json_safe(rows), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
