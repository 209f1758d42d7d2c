"""Steps per second of ``RedundantAvoid-v0`` against Gymnasium's ``Reacher-v5`` and ``CartPole-v1``, in one run.

    python scripts/bench_env.py [--json out.json] [--repeats 5] [--steps 2000] [--cold-start]

What is measured and how: ``--help``, or :mod:`agents.evaluation.benchmarks` (``bench_env_main`` is this command line,
the
same as ``redundant-avoid bench``; ``env_cases``, ``measure``, ``env_table`` and ``cold_start_times`` the library).
"""

import sys

from agents.evaluation.benchmarks import bench_env_main

if __name__ == "__main__":
    sys.exit(bench_env_main())
