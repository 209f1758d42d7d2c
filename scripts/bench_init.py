"""Inits per second of every level (``gym.make`` and the first ``reset``), by Gymnasium's own ``benchmark_init``,
and each level's rate as a fraction of level 0's, measured in the same run.

    python scripts/bench_init.py [--duration 5] [--repeats 3] [--seed 0]

Every level is made and reset once before timing (numba loads its compiled cache on the first use). The rates are
medians over ``--repeats`` runs of ``--duration`` seconds each, the levels interleaved so that a busy machine
slows them alike; only the ratios are comparable across machines.
"""

import argparse
import statistics
import sys

import gymnasium as gym
from gymnasium.utils.performance import benchmark_init

from redundant_avoid_env import LEVELS


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=5.0, help="seconds per benchmark_init run (default 5)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per level, median taken (default 3)")
    parser.add_argument("--seed", type=int, default=None, help="seed of each first reset (default: none)")
    args = parser.parse_args(argv)
    if args.duration <= 0 or args.repeats < 1:
        parser.error("--duration must be > 0 and --repeats >= 1")
    env_ids = list(LEVELS)
    for env_id in env_ids:  # warm-up: compiled caches, lazy imports
        gym.make(env_id).reset(seed=0)
    rates: dict[str, list[float]] = {env_id: [] for env_id in env_ids}
    for _ in range(args.repeats):
        for env_id in env_ids:
            rates[env_id].append(benchmark_init(lambda env_id=env_id: gym.make(env_id), args.duration, args.seed))
    reference = statistics.median(rates[env_ids[0]])
    print(f"{'id':<28} {'inits/s (median)':>17} {'runs':>24} {'/ level 0':>10}")
    for env_id in env_ids:
        median = statistics.median(rates[env_id])
        runs = " ".join(f"{r:.0f}" for r in rates[env_id])
        print(f"{env_id:<28} {median:>17.1f} {runs:>24} {median / reference:>10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
