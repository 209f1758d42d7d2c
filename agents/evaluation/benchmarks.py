"""Benchmarks with their reference measured in the same run: the env's speed, and the factor-graph planner's.

The env (``scripts/bench_env.py``): :func:`env_cases`, :func:`measure` (every case once per repeat, interleaved),
:func:`env_table` (medians; compare the *ratios* against ``Reacher-v5``, same moment, same load) and
:func:`cold_start_times` (the first ``gym.make`` + ``reset`` + ``step`` in a new process with an empty numba cache).
The planner (``scripts/bench_planner.py``): :func:`planner_timing_lines`, :func:`planner_table` and
:func:`certify_lines` yield their Markdown lines as they are measured.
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
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import redundant_avoid_env  # noqa: F401  (registers RedundantAvoid-v0)
from agents.evaluation.harness import run_episodes
from agents.evaluation.reports import wilson_interval
from agents.policies.planner import certify_episodes, make_planner_policy, success_over_certified
from agents.policies.registry import resolve_policy
from redundant_avoid_env import planning
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController
from redundant_avoid_env.evaluation import rollout_report
from redundant_avoid_env.planning import factors as planning_factors
from redundant_avoid_env.scenarios import Instance, TrapSampling, sample_report_instances, sample_trap_instance

__all__ = ["PLANNER_POLICIES", "PLANNER_PROTOCOLS", "REFERENCE", "bench_env_main", "certify_lines", "cold_start",
           "cold_start_times", "env_cases", "env_table", "evaluation_case", "machine_info", "measure", "planner_table",
           "planner_timing_lines", "single_env_case", "trap_instances", "vector_env_case"]

#: The env every ratio is taken against.
REFERENCE = "Reacher-v5"
#: ``name -> (unit, timer)``; a timer returns its figure in that unit.
Cases = dict[str, tuple[str, Callable[[], float]]]

# ----------------------------------------------------------------------------------------------------------
# The env
# ----------------------------------------------------------------------------------------------------------


def single_env_case(env_id: str, steps: int, **kwargs: Any) -> Callable[[], float]:
    """A timer of ``steps`` steps of ``gym.make(env_id, **kwargs)`` (default wrappers, actions sampled beforehand,
    ``reset()`` when an episode ends, as an RL loop would): returns steps per second."""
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
    """A timer of the Table-1 evaluation (:func:`rollout_report` on ``sample_report_instances(default_rng(0),
    episodes)``) with ``config``: returns seconds."""
    arm = PlanarArm()
    controller = NullSpaceController(arm, config)
    instances = sample_report_instances(np.random.default_rng(0), episodes)

    def run() -> float:
        start = time.perf_counter()
        rollout_report(arm, controller, instances, frames=frames)
        return time.perf_counter() - start

    return run


def env_cases(steps: int, vector_sizes: Sequence[int], vector_steps: int, evaluation: bool) -> Cases:
    """The env benchmark's cases: the references, both action modes, the vector env at each size (and residual
    mode at the largest), and the two Table-1 evaluations when ``evaluation``."""
    cases: Cases = {}
    cases[REFERENCE] = ("steps/s", single_env_case(REFERENCE, steps))
    cases["CartPole-v1"] = ("steps/s", single_env_case("CartPole-v1", steps))
    for mode in ("joint_velocity", "residual"):
        cases[f"RedundantAvoid-v0 {mode}"] = ("steps/s", single_env_case("RedundantAvoid-v0", steps, action_mode=mode))
    for n in vector_sizes:
        cases[f"RedundantAvoid-v0 vector N={n}"] = ("env-steps/s", vector_env_case(n, vector_steps))
    # Residual mode with random residuals: the controller reaches most goals in ~20-40 steps, so resets (the strict
    # protocol's rejection sampling) weigh far more than with random joint velocities.
    n = max(vector_sizes)
    cases[f"RedundantAvoid-v0 vector N={n} residual"] = ("env-steps/s", vector_env_case(n, vector_steps, "residual"))
    if evaluation:
        report = ControllerConfig.report(1.5, trigger_distance=1.2, obstacle_radius=1.0)
        cases["Table-1 eval 5000x200 report controller"] = ("s", evaluation_case(report))
        cases["Table-1 eval 5000x200 default controller"] = ("s", evaluation_case(ControllerConfig()))
    return cases


def measure(cases: Cases, repeats: int) -> dict[str, list[float]]:
    """Every case once untimed (JIT compile or cache load, model load), then ``repeats`` rounds of every case."""
    for _, timer in cases.values():
        timer()
    samples: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, (_, timer) in cases.items():
            samples[name].append(timer())
    return samples


def env_table(cases: Cases, samples: dict[str, list[float]]) -> tuple[str, list[dict[str, Any]]]:
    """The printed table and its rows (median, samples, ratio against :data:`REFERENCE` for rates)."""
    ref_samples = samples[REFERENCE]
    ref = statistics.median(ref_samples)
    rows: list[dict[str, Any]] = []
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


_FIRST_STEP = """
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
    out = subprocess.run([sys.executable, "-c", _FIRST_STEP.format(mode=mode)], env=env, capture_output=True,
                         text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def cold_start_times() -> dict[str, float]:
    """:func:`cold_start` with a fresh cache for both action modes, and again with the residual cache warm."""
    times: dict[str, float] = {}
    for mode in ("joint_velocity", "residual"):
        with tempfile.TemporaryDirectory() as cache:
            times[f"fresh install, {mode}"] = cold_start(mode, cache)
            if mode == "residual":
                times["cache warm, residual"] = cold_start(mode, cache)
    return times


def machine_info() -> dict[str, Any]:
    """The versions and the machine the figures were measured on."""
    return {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
    }


BENCH_ENV_DESCRIPTION = """\
Steps per second of ``RedundantAvoid-v0`` against Gymnasium's ``Reacher-v5`` and ``CartPole-v1``, in one run.

    python scripts/bench_env.py [--json out.json] [--repeats 5] [--steps 2000] [--cold-start]

Every case is run once untimed (JIT compile or cache load), then the cases are interleaved per repeat so that load
from other processes hits all alike: compare the *ratios* against ``Reacher-v5`` (medians over the repeats). Cases:
the single envs (``gym.make`` with default wrappers, resets timed as part of stepping), the vector env at each
size (env-steps/s, autoreset included) and the 5000 x 200 Table-1 evaluation with the report's and the default
controller (seconds). ``--cold-start``: also the first ``gym.make`` + ``reset`` + ``step`` with an empty numba
cache in a new process, for both action modes, and again with the cache warm.
"""


def bench_env_main(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``scripts/bench_env.py`` / ``redundant-avoid bench``: the env benchmark's command line."""
    parser = argparse.ArgumentParser(prog=prog, description=BENCH_ENV_DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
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


# ----------------------------------------------------------------------------------------------------------
# The planner
# ----------------------------------------------------------------------------------------------------------

PLANNER_POLICIES = ("baseline", "look_ahead_filter", "planner")
PLANNER_PROTOCOLS = ("trap", "trap_moving", "random")


def trap_instances(n: int, seed: int, moving: bool) -> list[Instance]:
    """``n`` seeded ``trap`` instances, static or moving (obstacle speeds 0.05 … 0.2)."""
    rng = np.random.default_rng(seed)
    sampling = TrapSampling(speed_range=(0.05, 0.2) if moving else (0.0, 0.0))
    return [sample_trap_instance(rng, PlanarArm(), sampling)[0] for _ in range(n)]


def _time_plans(instances: list[Instance], config: planning.PlannerConfig) -> tuple[np.ndarray, int]:
    times, feasible = [], 0
    for inst in instances:
        plan = planning.plan_instance(inst, config)
        times.append(plan.solve_time)
        feasible += plan.feasible
    return np.array(times), feasible


def _python_callbacks() -> dict[str, Any]:
    """Swap the compiled factor functions for their plain-Python originals where they are looked up (the planner's
    factors module); returns what to restore."""
    names = ("_positions", "_interval_error", "_goal_error", "_ik")
    saved = {name: getattr(planning_factors, name) for name in names}
    for name in names:
        setattr(planning_factors, name, saved[name].py_func)
    return saved


def planner_timing_lines(instances: int, seed: int, horizons: Sequence[int], reference_instances: int
                         ) -> Iterator[str]:
    """The planning time per plan (median, p95, max) of ``instances`` seeded trap instances, static and moving, for
    each horizon, then the same planner on plain-Python callbacks as the reference: yields the lines."""
    planning.plan_instance(trap_instances(1, 999, False)[0])  # compile (numba cache) outside the timing
    yield f"planning time per plan, {instances} seeded trap instances each (seed {seed}), this machine"
    yield "| instances | T (states) | median ms | p95 ms | max ms | feasible |"
    yield "|---|---|---|---|---|---|"
    for moving in (False, True):
        batch = trap_instances(instances, seed, moving)
        for n_intervals in horizons:
            times, feasible = _time_plans(batch, planning.PlannerConfig(n_intervals=n_intervals))
            label = "moving" if moving else "static"
            yield (f"| {label} | {n_intervals + 1} | {1000 * np.median(times):.1f} | "
                   f"{1000 * np.percentile(times, 95):.1f} | {1000 * times.max():.1f} | {feasible}/{len(batch)} |")
    # Reference in the same run: identical planner, plain-Python callbacks, on the first instances.
    n_ref = min(reference_instances, instances)
    batch = trap_instances(n_ref, seed, False)
    config = planning.PlannerConfig(n_intervals=horizons[0])
    compiled, _ = _time_plans(batch, config)
    saved = _python_callbacks()
    try:
        python, _ = _time_plans(batch, config)
    finally:
        for name, value in saved.items():
            setattr(planning_factors, name, value)
    yield (f"\nreference, first {n_ref} static instances, T = {horizons[0] + 1}: plain-Python callbacks median "
           f"{1000 * np.median(python):.1f} ms vs compiled {1000 * np.median(compiled):.1f} ms "
           f"(x{np.median(python) / np.median(compiled):.1f})")


def _evaluate(job: tuple[str, str, int, int]) -> dict[str, Any]:
    """One row of :func:`planner_table` (a worker process's job)."""
    policy_name, protocol, episodes, seed = job
    if policy_name == "planner":
        predict, env_kwargs = make_planner_policy(seed=0)
    else:
        resolved = resolve_policy(policy_name)
        predict, env_kwargs = resolved.predict, resolved.env_kwargs
    start = time.perf_counter()
    run = run_episodes(predict, episodes, seed=seed, env_kwargs={**env_kwargs, "scenario": protocol}, n_envs=32)
    r = run.results
    reached = r.steps_to_goal[r.steps_to_goal >= 0]
    return {"policy": policy_name, "protocol": protocol, "episodes": int(r.episodes),
            "success": int(r.success.sum()), "collided": int(r.collided.sum()),
            "median_steps_to_goal": float(np.median(reached)) if reached.size else None,
            "wall_seconds": time.perf_counter() - start}


def _ci(successes: int, n: int) -> str:
    lo, hi = wilson_interval(successes, n)
    return f"[{100 * lo:.1f}, {100 * hi:.1f}]"


def planner_table(episodes: int, seed: int, policies: Sequence[str] = PLANNER_POLICIES,
                  protocols: Sequence[str] = PLANNER_PROTOCOLS, workers: int = 2
                  ) -> tuple[list[str], list[dict[str, Any]]]:
    """Success and collisions (Wilson 95 % intervals) of each policy on the same ``episodes`` seeded held-out
    episodes of each protocol (:func:`agents.evaluation.harness.run_episodes`, seed ``seed``): the Markdown lines and
    the rows (counts)."""
    jobs = [(p, proto, episodes, seed) for proto in protocols for p in policies]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(_evaluate, jobs))
    lines = [f"{episodes} seeded episodes per protocol (run_episodes seed {seed}); Wilson 95 % intervals",
             "| protocol | policy | success | 95 % CI | collisions | 95 % CI | median steps | wall s |",
             "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        n = row["episodes"]
        steps = row["median_steps_to_goal"]
        lines.append(f"| {row['protocol']} | {row['policy']} | {100 * row['success'] / n:.1f} % | "
                     f"{_ci(row['success'], n)} | {100 * row['collided'] / n:.1f} % | {_ci(row['collided'], n)} | "
                     f"{steps if steps is not None else '-'} | {row['wall_seconds']:.0f} |")
    return lines, rows


def certify_lines(episodes: int, seed: int, protocols: Sequence[str], workers: int = 2) -> Iterator[str]:
    """The feasibility oracle on :func:`planner_table`'s episodes: the certified share, and the baseline's success
    raw and over the certified episodes; yields the Markdown lines."""
    baseline = resolve_policy("baseline")
    yield (f"feasibility oracle (CERTIFY_CONFIG) on {episodes} episodes per protocol, run_episodes seed "
           f"{seed}, n_envs 32")
    yield "| protocol | certified solvable | 95 % CI | baseline success | baseline over certified | oracle s |"
    yield "|---|---|---|---|---|---|"
    for protocol in protocols:
        kwargs = {"scenario": protocol}
        start = time.perf_counter()
        plans = certify_episodes(episodes, seed, kwargs, n_envs=32, workers=workers)
        wall = time.perf_counter() - start
        run = run_episodes(baseline.predict, episodes, seed, {**baseline.env_kwargs, **kwargs}, n_envs=32)
        summary = success_over_certified(run.results.success, plans)
        yield (f"| {protocol} | {summary['certified']}/{summary['episodes']} "
               f"({100 * summary['certified_rate']:.1f} %) | {_ci(summary['certified'], summary['episodes'])} | "
               f"{100 * summary['success_rate']:.1f} % | {100 * summary['success_over_certified']:.1f} % | "
               f"{wall:.0f} |")
