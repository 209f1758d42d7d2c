#!/usr/bin/env python
"""A run's learning curve re-measured from its checkpoints, acting as the policy will be deployed.

    python scripts/evaluate_checkpoints.py runs/ee_sac/seed0 --episodes 200 --seed 5000 --stochastic \\
        --out runs/ee_sac/seed0/sampled --trust-pickle

The periodic evaluation of training uses one mode (``--stochastic`` runs: the sampled policy, else its mean
action); this evaluates every ``checkpoints/*.zip`` (and the final ``model.zip``) in either, on the same seeded
episodes, and writes ``learning_curve.csv`` into ``--out`` for ``scripts/plot_rliable.py``. The checkpoints are
SB3 pickles: pass ``--trust-pickle`` for runs you made. A front end of
:func:`agents.evaluation.curves.checkpoint_curve`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.evaluation.curves import checkpoint_curve, write_learning_curve


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a run folder of redundant-avoid train (with checkpoints/)")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=5000, help="the evaluation episodes' seed (validation: 5000)")
    parser.add_argument("--n-envs", type=int, default=50)
    parser.add_argument("--stochastic", action="store_true", help="sample the policy (default: its mean action)")
    parser.add_argument("--out", type=Path, required=True, help="folder for learning_curve.csv")
    parser.add_argument("--trust-pickle", action="store_true", help="unpickle the run's SB3 checkpoints")
    args = parser.parse_args()
    try:
        rows = checkpoint_curve(args.run, args.episodes, args.seed, not args.stochastic, args.n_envs,
                                trust_pickle=args.trust_pickle)
    except ValueError as error:
        parser.error(str(error))
    path = write_learning_curve(args.out, rows)
    for row in rows:
        print(f"{row['timesteps']:>9d}  success {row['success_rate']:.3f}  collisions {row['collision_rate']:.3f}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
