"""Long fuzzing runs of the env (the suite's hypothesis state machines run a few hundred short examples).

Cycles over every constructor option that changes the code path and drives a vector env and a ``gym.make`` single
env with random valid and invalid actions, resets, seeds, copies and pickles (what is checked:
:mod:`redundant_avoid_env.fuzzing`, whose ``run_fuzz`` this runs). Prints its counts; exits 1 on any failed check.

    python scripts/fuzz.py --steps 1000000 --seed 0
"""

from __future__ import annotations

import argparse
import sys

from redundant_avoid_env.fuzzing import run_fuzz


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=1_000_000, help="env steps in all (vector rows + single)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the configurations, actions and options")
    parser.add_argument("--num-envs", type=int, default=16, help="sub-envs of each vector env")
    parser.add_argument("--steps-per-config", type=int, default=3200, help="vector-env steps per configuration")
    args = parser.parse_args(argv)
    report = run_fuzz(args.steps, args.seed, args.num_envs, args.steps_per_config)
    print("\n".join(report.lines()))
    return 1 if report.failures else 0


if __name__ == "__main__":
    sys.exit(main())
