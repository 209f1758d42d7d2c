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
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import redundant_avoid_env  # noqa: E402,F401  (registers RedundantAvoid-v0)
from redundant_avoid_env.arm import PlanarArm  # noqa: E402
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController  # noqa: E402
from redundant_avoid_env.evaluation import rollout_report  # noqa: E402
from redundant_avoid_env.scenarios import sample_report_instances  # noqa: E402

REFERENCE = "Reacher-v5"


def single_env_case(env_id: str, steps: int, **kwargs: object) -> Callable[[], float]:
    """A timer of ``steps`` steps of ``gym.make(env_id, **kwargs)``: returns steps per second."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    seed = iter(range(1_000_000))

    def run() -> float:
        env.reset(seed=next(seed))
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - start)

    return run


def vector_env_case(num_envs: int, steps: int, action_mode: str = "joint_velocity") -> Callable[[], float]:
    """A timer of ``steps`` batched steps of the vector env: returns env-steps per second.

    Reset once; every call goes on stepping. With ``steps`` >= the episode length (200) every window holds each
    sub-env's truncation and autoreset once (more for early terminations): the reset share an RL loop sees."""
    env = gym.make_vec("RedundantAvoid-v0", num_envs=num_envs, vectorization_mode="vector_entry_point",
                       action_mode=action_mode)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=0)

    def run() -> float:
        start = time.perf_counter()
        for action in actions:
            env.step(action)  # NEXT_STEP autoreset (the default): a finished sub-env restarts on its next step
        return num_envs * steps / (time.perf_counter() - start)

    return run


def evaluation_case(config: ControllerConfig, episodes: int = 5000, frames: int = 200) -> Callable[[], float]:
    """A timer of the Table-1 evaluation with ``config``: returns seconds."""
    arm = PlanarArm()
    controller = NullSpaceController(arm, config)
    instances = sample_report_instances(np.random.default_rng(0), episodes)

    def run() -> float:
        start = time.perf_counter()
        rollout_report(arm, controller, instances, frames=frames)
        return time.perf_counter() - start

    return run


def build_cases(steps: int, vector_sizes: list[int], vector_steps: int, evaluation: bool
                ) -> dict[str, tuple[str, Callable[[], float]]]:
    """name -> (unit, timer)."""
    cases: dict[str, tuple[str, Callable[[], float]]] = {}
    cases[REFERENCE] = ("steps/s", single_env_case(REFERENCE, steps))
    cases["CartPole-v1"] = ("steps/s", single_env_case("CartPole-v1", steps))
    for mode in ("joint_velocity", "residual"):
        cases[f"RedundantAvoid-v0 {mode}"] = ("steps/s", single_env_case("RedundantAvoid-v0", steps, action_mode=mode))
    for n in vector_sizes:
        cases[f"RedundantAvoid-v0 vector N={n}"] = ("env-steps/s", vector_env_case(n, vector_steps))
    # Residual mode with random residuals: the controller reaches most goals in ~20-40 steps, so resets (the strict
    # protocol's rejection sampling, in Python per sub-env) weigh far more than with random joint velocities.
    n = max(vector_sizes)
    cases[f"RedundantAvoid-v0 vector N={n} residual"] = ("env-steps/s", vector_env_case(n, vector_steps, "residual"))
    if evaluation:
        report = ControllerConfig.report(1.5, trigger_distance=1.2, obstacle_radius=1.0)
        cases["Table-1 eval 5000x200 report controller"] = ("s", evaluation_case(report))
        cases["Table-1 eval 5000x200 default controller"] = ("s", evaluation_case(ControllerConfig()))
    return cases


def measure(cases: dict[str, tuple[str, Callable[[], float]]], repeats: int) -> dict[str, list[float]]:
    for _, timer in cases.values():  # warm-up: JIT compile / cache load, first-call costs
        timer()
    samples: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, (_, timer) in cases.items():
            samples[name].append(timer())
    return samples


FIRST_STEP = """
import time
start = time.perf_counter()
import gymnasium as gym
import redundant_avoid_env
env = gym.make("RedundantAvoid-v0", action_mode={mode!r})
env.reset(seed=0)
env.step(env.action_space.sample())
print(time.perf_counter() - start)
"""


def cold_start(mode: str, cache_dir: str) -> float:
    """Seconds of the first make + reset + step in a new process whose numba cache is ``cache_dir``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    out = subprocess.run([sys.executable, "-c", FIRST_STEP.format(mode=mode)], env=env, capture_output=True,
                         text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def table(cases: dict[str, tuple[str, Callable[[], float]]], samples: dict[str, list[float]]
          ) -> tuple[str, list[dict[str, object]]]:
    ref_samples = samples[REFERENCE]
    ref = statistics.median(ref_samples)
    rows: list[dict[str, object]] = []
    lines = [f"{'case':<44} {'median':>14} {'unit':<12} {'min..max':>25} {'vs Reacher':>10}"]
    for name, (unit, _) in cases.items():
        values = samples[name]
        median = statistics.median(values)
        # Ratio per repeat (same moment, same load), then the median of those.
        ratio = statistics.median(v / r for v, r in zip(values, ref_samples, strict=True)) if unit != "s" else None
        rows.append({"case": name, "unit": unit, "median": median, "samples": values, "ratio_vs_reacher": ratio})
        ratio_text = f"{ratio:9.2f}x" if ratio is not None else ""
        spread = f"{min(values):,.1f}..{max(values):,.1f}"
        lines.append(f"{name:<44} {median:>14,.1f} {unit:<12} {spread:>25} {ratio_text:>10}")
    lines.append(f"(median {REFERENCE}: {ref:,.0f} steps/s)")
    return "\n".join(lines), rows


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

    results: dict[str, object] = {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "repeats": args.repeats,
        "steps": args.steps,
        "vector_steps": args.vector_steps,
    }
    if args.cold_start:
        cold: dict[str, float] = {}
        for mode in ("joint_velocity", "residual"):
            with tempfile.TemporaryDirectory() as cache:
                cold[f"fresh install, {mode}"] = cold_start(mode, cache)
                if mode == "residual":
                    cold["cache warm, residual"] = cold_start(mode, cache)
        for name, seconds in cold.items():
            print(f"first gym.make + reset + step ({name}): {seconds:.1f} s")
        results["first_step_seconds"] = cold
    start = time.perf_counter()
    cases = build_cases(args.steps, args.vector_sizes, args.vector_steps, not args.no_eval)
    samples = measure(cases, args.repeats)
    text, rows = table(cases, samples)
    print(text)
    print(f"({time.perf_counter() - start:.0f} s)\n", flush=True)
    results["cases"] = rows
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
