#!/usr/bin/env python
"""Several policies side by side on the same seeded episodes: a markdown table, JSON and a bar chart.

Example::

    python scripts/compare.py --policies baseline models/residual_ppo models/direct_ppo random \\
        --scenario random --protocol strict --moving --episodes 2000 --seed 123 \\
        --json docs/figures/compare.json --png docs/figures/compare.png

Every policy runs on the env engine of ``scripts/evaluate.py`` (the vector env), so all of them meet exactly the
same goals, starts and obstacle motions (sub-env ``i`` of ``--n-envs`` is seeded ``seed + i``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import evaluate  # noqa: E402  (the sibling script)

METRICS = (
    ("success_rate", "success"),
    ("collision_rate", "collision"),
    ("not_reached_rate", "timeout"),
)


def compare(policies: list[str], common: list[str]) -> dict[str, dict]:
    """``{policy: summary}`` for each policy, every one on ``evaluate.py``'s env engine with ``common`` args."""
    rows = {}
    for policy in policies:
        args = evaluate.parse_args(["--policy", policy, "--engine", "env", *common])
        evaluation = evaluate.run_policy(args, evaluate.PlanarArm())
        record, _ = evaluate.build_outputs(args, evaluation)
        rows[policy] = record
    return rows


def markdown(rows: dict[str, dict]) -> str:
    lines = [
        "| policy | episodes | success | collision | timeout | mean min clearance | mean steps to goal "
        "| mean EE path | smoothness (RMS Δq̇) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for policy, r in rows.items():
        lines.append(
            f"| {policy} | {r['episodes']} | {100 * r['success_rate']:.2f} % | {100 * r['collision_rate']:.2f} % "
            f"| {100 * r['not_reached_rate']:.2f} % | {r['mean_min_clearance']:.3f} | {r['mean_steps_to_goal']:.1f} "
            f"| {r['mean_path_length']:.2f} | {r['mean_smoothness']:.4f} |"
        )
    return "\n".join(lines)


def bar_chart(rows: dict[str, dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(rows)
    x = np.arange(len(METRICS))
    width = 0.8 / max(len(names), 1)
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for k, name in enumerate(names):
        values = [100 * rows[name][key] for key, _ in METRICS]
        bars = ax.bar(x + (k - (len(names) - 1) / 2) * width, values, width, label=Path(name).name or name)
        ax.bar_label(bars, fmt="%.1f", fontsize=7, padding=1)
    ax.set_xticks(x, [label for _, label in METRICS])
    ax.set_ylabel("% of episodes")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncols=max(len(names), 1), frameon=False)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", required=True,
                        help="'baseline', 'look_ahead_filter', 'random' or paths of saved models")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--png", type=Path, default=None)
    parser.add_argument("--markdown", type=Path, default=None)
    args, common = parser.parse_known_args(argv)
    rows = compare(args.policies, common)
    first = next(iter(rows.values()))["config"]
    title = (f"{first['scenario']} / {first['protocol']}{' / moving' if first.get('moving') else ''}: "
             f"{first.get('episodes_requested') or len(first)} episodes, seed {first['seed']}")
    table = markdown(rows)
    print(f"## {title}\n\n{table}")
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(f"## {title}\n\n{table}\n")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(evaluate._json_safe(rows), indent=2) + "\n")
    if args.png is not None:
        bar_chart(rows, args.png, title)
    return 0


if __name__ == "__main__":
    sys.exit(main())
