#!/usr/bin/env python
"""Success and collision rate vs timesteps of several training runs on one figure (the README's learning curve).

    python scripts/plot_learning_curves.py models/residual_ppo models/direct_ppo --out docs/figures/learning_curve.png

Each run folder holds the ``learning_curve.csv`` written by ``scripts/train_ppo.py`` (its fixed, seeded evaluation
set). In residual mode the row at timestep 0 is the untrained policy, i.e. the analytic controller.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.training import read_learning_curve  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders (or learning_curve.csv files)")
    parser.add_argument("--labels", nargs="*", default=None)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = args.labels or [run.name for run in args.runs]
    fig, (ax_success, ax_collision) = plt.subplots(1, 2, figsize=(10, 3.8))
    for run, label in zip(args.runs, labels, strict=True):
        curve = read_learning_curve(run)
        steps = curve["timesteps"] / 1e6
        ax_success.plot(steps, 100 * curve["success_rate"], marker=".", label=label)
        ax_collision.plot(steps, 100 * curve["collision_rate"], marker=".", label=label)
    ax_success.set_ylabel("eval success rate (%)")
    ax_collision.set_ylabel("eval collision rate (%)")
    for ax in (ax_success, ax_collision):
        ax.set_xlabel("timesteps (millions)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("PPO on RedundantAvoid-v0 (fixed seeded evaluation set of scripts/train_ppo.py)", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    plt.close(fig)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
