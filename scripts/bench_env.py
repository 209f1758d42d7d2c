"""Steps per second of ``RedundantAvoid-v0`` against Gymnasium's ``Reacher-v5`` and ``CartPole-v1``, in one run.

    python scripts/bench_env.py [--json out.json] [--repeats 5] [--steps 2000] [--cold-start]

Everything is measured in this one process and, per repeat, interleaved (every case once, then every case again),
so that load from other processes hits all cases alike: compare the *ratios* (against ``Reacher-v5``), which are
what the targets are stated in. Figures are medians over the repeats.

* single envs: ``gym.make(id)`` with its default wrappers; actions sampled from the action space beforehand;
  ``reset()`` when an episode ends, timed as part of stepping (as an RL loop would);
* the vector env: ``gym.make_vec("RedundantAvoid-v0", num_envs=N, vectorization_mode="vector_entry_point")``,
  env-steps/s (``N`` times steps per second), autoreset included;
* the 5000-episode x 200-frame Table-1 evaluation (``evaluation.rollout_report`` with
  ``ControllerConfig.report(1.5, trigger_distance=1.2, obstacle_radius=1.0)`` on
  ``sample_report_instances(np.random.default_rng(0), 5000)``) and the same with the default controller: seconds.

Every case is run once before timing (numba's JIT compile or cache load, MuJoCo's model load).

``--cold-start``: also the seconds of the first ``gym.make`` + ``reset`` + ``step`` on a fresh install, i.e. with
an empty numba cache (a fresh ``NUMBA_CACHE_DIR`` in a new process: every kernel the env uses compiled), for
both action modes, and the same with the cache warm.

A front end of :mod:`agents.benchmarks` (``env_cases``, ``measure``, ``env_table``, ``cold_start_times``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.benchmarks import cold_start_times, env_cases, env_table, machine_info, measure  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", type=Path, help="write the figures to this JSON file")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats of every case (default 5)")
    parser.add_argument("--steps", type=int, default=2000, help="steps per repeat of the single envs (default 2000)")
    parser.add_argument("--vector-sizes", type=int, nargs="+", default=[64, 1024], help="vector env sizes")
    parser.add_argument("--vector-steps", type=int, default=200,
                        help="batched steps per repeat of the vector env (default 200: one episode length)")
    parser.add_argument("--no-eval", action="store_true", help="skip the Table-1 evaluation timings")
    parser.add_argument("--cold-start", action="store_true",
                        help="also time the first gym.make + reset + step with an empty numba cache")
    args = parser.parse_args(argv)

    results: dict[str, object] = {**machine_info(), "repeats": args.repeats, "steps": args.steps,
                                  "vector_steps": args.vector_steps}
    if args.cold_start:
        cold = cold_start_times()
        for name, seconds in cold.items():
            print(f"first gym.make + reset + step ({name}): {seconds:.1f} s")
        results["first_step_seconds"] = cold
    start = time.perf_counter()
    cases = env_cases(args.steps, args.vector_sizes, args.vector_steps, not args.no_eval)
    samples = measure(cases, args.repeats)
    text, rows = env_table(cases, samples)
    print(text)
    print(f"({time.perf_counter() - start:.0f} s)\n", flush=True)
    results["cases"] = rows
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
