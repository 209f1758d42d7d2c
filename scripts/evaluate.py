#!/usr/bin/env python
"""Evaluate a policy on the report's scenarios and on the two random protocols; print the report's Table 1.

Examples::

    python scripts/evaluate.py --policy baseline --scenario random --protocol report --episodes 5000 --seed 0 \\
        --controller report --alpha 1.5 --json docs/figures/table1_report_alpha1.5.json
    python scripts/evaluate.py --scenario random --protocol strict --episodes 5000 --moving
    python scripts/evaluate.py --scenario on_path --controller report --alpha 0.5
    python scripts/evaluate.py --scenario all

What is run (``--engine auto``):

| ``--scenario`` | ``--protocol`` | policy | engine: instances and rollout |
|---|---|---|---|
| ``random`` | ``report`` | baseline | rollout: ``sample_report_instances``, ``rollout_report`` (Table 1's count) |
| ``random`` | ``report`` | others | env: ``random_report`` scenario (same distribution, unfiltered), strict scoring |
| ``random`` | ``strict`` | any | env: feasible draws of the ``random`` scenario, 200 steps |
| a name / ``all`` | (ignored) | any | env: that named scenario (each), ``--frames`` (100) steps |

The baseline with ``--controller report`` always runs on the rollouts (``rollout_report`` / ``rollout_strict``),
since the env would cap its unlimited joint speed at ``max_joint_speed``. On the env engine every policy meets the
same seeded episodes: sub-env ``i`` of ``--n-envs`` draws its episodes from the generator seeded ``seed + i``.

Controllers (``--controller``):

* ``report`` — ``ControllerConfig.report(alpha)``: the report's notebook (constant ``λ = α``, constant 0.2 avoiding
  step away from the closest joint or link midpoint, plain pseudo-inverses). Under the report protocol it is
  triggered 1.2 from the obstacle centre, whose collision distance is 1.0 (Table 1's runs); elsewhere the
  obstacle radius is 0.5 and the trigger 1.2 (the named scenarios).
* ``default`` — this project's ``ControllerConfig()`` (smooth ``λ`` in clearance, proximity avoiding speed, …).
  ``--alpha`` is ignored for it unless ``--constant-lambda`` is also given, which runs
  ``ControllerConfig().with_(lambda_mode="constant", alpha=alpha)``.

``--alpha`` defaults to 1.5 for ``--scenario random`` (Table 1) and to 1.0 for named scenarios (the value that
every figure of the report shows).

Moving obstacles (``--moving``, strict protocol): speed uniform in [0.05, 0.2] per step, random heading; like the
env, each moving obstacle bounces off a keep-out disc around the base of radius ``min(radius + 1.0, |centre|)``
(never more than its start distance). Static obstacles never move, so the keep-out changes nothing for them.

Policies (``--policy``): ``baseline`` (the analytic controller; residual mode with a zero action on the env),
``random`` (uniform joint velocities) or a saved Stable-Baselines3 model (a ``.zip`` or a run folder of
``scripts/train_ppo.py``; its ``config.json`` gives the action mode, its ``vecnormalize.pkl`` the observation
normalization). ``scripts/compare.py`` runs several side by side.

Timing: ``wall_seconds`` is the rollout only (``time.perf_counter`` around it, worker start-up included),
``total_seconds`` all of ``main`` (sampling, rollout, tables; not the imports). The rollout is split into
``--workers`` processes (default: the available CPUs, at most 8; 1 below 1000 episodes). Episodes are independent
and every kernel works row by row, so the numbers do not depend on ``--workers`` (the tests check it).

Output: a Markdown report on stdout (and in ``--markdown``), and with ``--json`` the summary of
:meth:`EpisodeResults.summary` plus ``wall_seconds``, ``total_seconds``, ``config`` and, for the strict protocol,
``infeasible_share``. Non-finite numbers are written as ``null`` (strict JSON).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation import run_episodes
from agents.policies import POLICY_NAMES, resolve_policy
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController
from redundant_avoid_env.env import DEFAULT_SPEED_RANGE
from redundant_avoid_env.evaluation import EpisodeResults, rollout_report, rollout_strict
from redundant_avoid_env.obstacles import keepout_radii
from redundant_avoid_env.scenarios import (
    NAMED_SCENARIOS,
    RANDOM_FRAMES,
    REPORT_COLLISION_DISTANCE,
    REPORT_FRAMES,
    REPORT_TRIGGER_DISTANCE,
    Instance,
    StrictSampling,
    is_feasible,
    sample_report_instances,
    sample_strict_instance,
)

PROTOCOLS = ("report", "strict")
CONTROLLERS = ("default", "report")
SCENARIO_CHOICES = ("random", "all", *NAMED_SCENARIOS)
MOVING_SPEED_RANGE = DEFAULT_SPEED_RANGE  # the env's default (the report's moving obstacles: 0.134, 0.17)
ENGINES = ("auto", "rollout", "env")
BASE_KEEPOUT = 1.0  # as the env's default: keep-out radius = min(radius + 1.0, start distance)
RANDOM_ALPHA = 1.5  # Table 1
NAMED_ALPHA = 1.0  # in every figure of the report
PARALLEL_MIN_EPISODES = 1000
MAX_WORKERS = 8

#: Table 1 of the report (5000 runs, alpha 1.5, 200 frames): (count, percent) in the report's row order.
REPORT_TABLE1 = {
    "collision_and_not_reached": (288, 5.76),
    "collision_and_reached": (332, 6.64),
    "no_collision_and_not_reached": (376, 7.52),
    "success": (4004, 80.08),
}
TABLE_ROWS = (
    ("collision_and_not_reached", "True", "True", "Goal out of reach / ran out of frames"),
    ("collision_and_reached", "True", "False", "Low alpha value"),
    ("no_collision_and_not_reached", "False", "True", "Failure scenario"),
    ("success", "False", "False", "Success!"),
)


# ----------------------------------------------------------------------------------------------------------
# Rollouts (parallel over contiguous chunks of the batch)
# ----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RolloutJob:
    """Everything a worker process needs to run one chunk (picklable)."""

    protocol: str  # "report" or "strict"
    link_lengths: tuple[float, ...]
    config: ControllerConfig
    instances: Instance
    frames: int
    base_keepout: np.ndarray | float = 0.0


def _run_job(job: RolloutJob) -> EpisodeResults:
    arm = PlanarArm(job.link_lengths)
    controller = NullSpaceController(arm, job.config)
    if job.protocol == "report":
        return rollout_report(arm, controller, job.instances, frames=job.frames)
    return rollout_strict(arm, controller, job.instances, frames=job.frames, base_keepout=job.base_keepout)


def _slice_instance(instance: Instance, rows: slice) -> Instance:
    return Instance(instance.q0[rows], instance.goal[rows], instance.centers[rows], instance.velocities[rows],
                    instance.radii[rows], name=instance.name)


def _concatenate(results: Sequence[EpisodeResults]) -> EpisodeResults:
    if len(results) == 1:
        return results[0]
    names = EpisodeResults.__dataclass_fields__
    return EpisodeResults(**{name: np.concatenate([getattr(r, name) for r in results]) for name in names})


def default_workers(n_episodes: int) -> int:
    if n_episodes < PARALLEL_MIN_EPISODES:
        return 1
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, MAX_WORKERS))


def run_rollout(job: RolloutJob, workers: int) -> EpisodeResults:
    """``job`` split into ``workers`` contiguous chunks run in worker processes; results in episode order."""
    n = job.instances.q0.shape[0]
    workers = max(1, min(workers, n))
    if workers == 1:
        return _run_job(job)
    bounds = np.linspace(0, n, workers + 1).astype(int)
    keepout = np.asarray(job.base_keepout, dtype=np.float64)
    jobs = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        rows = slice(int(lo), int(hi))
        jobs.append(RolloutJob(job.protocol, job.link_lengths, job.config, _slice_instance(job.instances, rows),
                               job.frames, keepout[rows] if keepout.ndim else job.base_keepout))
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else None
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method)) as pool:
        return _concatenate(list(pool.map(_run_job, jobs)))


# ----------------------------------------------------------------------------------------------------------
# Instances
# ----------------------------------------------------------------------------------------------------------


def stack_instances(instances: Sequence[Instance], name: str) -> Instance:
    return Instance(
        np.stack([i.q0 for i in instances]),
        np.stack([i.goal for i in instances]),
        np.stack([i.centers for i in instances]),
        np.stack([i.velocities for i in instances]),
        np.stack([i.radii for i in instances]),
        name=name,
    )


def base_keepout(instance: Instance, margin: float = BASE_KEEPOUT) -> np.ndarray:
    """The env's keep-out rule per obstacle (:func:`~redundant_avoid_env.obstacles.keepout_radii`), ``(E, K)``."""
    return keepout_radii(instance.centers, instance.radii, margin)


def sample_strict(rng: np.random.Generator, arm: PlanarArm, sampling: StrictSampling,
                  n_episodes: int) -> tuple[Instance, int]:
    """``n_episodes`` feasible strict instances drawn one by one, stacked, and the number of rejected draws."""
    accepted = []
    rejected = 0
    for _ in range(n_episodes):
        instance, n_rejected = sample_strict_instance(rng, arm, sampling)
        accepted.append(instance)
        rejected += n_rejected
    return stack_instances(accepted, "random-strict"), rejected


# ----------------------------------------------------------------------------------------------------------
# Policies
# ----------------------------------------------------------------------------------------------------------


@dataclass
class Evaluation:
    """What a runner returns: per-block results and whatever the JSON should also hold."""

    results: dict[str, EpisodeResults]  # "random" or one entry per named scenario
    wall_seconds: float
    extra: dict[str, Any] = field(default_factory=dict)


def controller_config(args: argparse.Namespace, scenario_is_random: bool) -> ControllerConfig:
    alpha = args.alpha if args.alpha is not None else (RANDOM_ALPHA if scenario_is_random else NAMED_ALPHA)
    if args.controller == "report":
        if scenario_is_random and args.protocol == "report":
            return ControllerConfig.report(alpha, trigger_distance=REPORT_TRIGGER_DISTANCE,
                                           obstacle_radius=REPORT_COLLISION_DISTANCE)
        return ControllerConfig.report(alpha)
    config = ControllerConfig()
    if args.constant_lambda:
        config = config.with_(lambda_mode="constant", alpha=alpha)
    return config.with_(**args.controller_options)


def run_baseline(args: argparse.Namespace, arm: PlanarArm) -> Evaluation:
    """The analytic controller under the batched numpy rollouts."""
    link_lengths = tuple(float(x) for x in arm.link_lengths)
    extra: dict[str, Any] = {}
    if args.scenario == "random":
        config = controller_config(args, scenario_is_random=True)
        frames = args.frames if args.frames is not None else RANDOM_FRAMES
        rng = np.random.default_rng(args.seed)
        workers = args.workers if args.workers is not None else default_workers(args.episodes)
        if args.protocol == "report":
            instances = sample_report_instances(rng, args.episodes, arm.n_joints)
            job = RolloutJob("report", link_lengths, config, instances, frames)
            # Kept as the report did, but counted: how many the strict protocol would have rejected.
            infeasible = ~is_feasible(arm, instances, StrictSampling(radius=REPORT_COLLISION_DISTANCE))
            extra["infeasible_instances"] = int(infeasible.sum())
        else:
            sampling = StrictSampling(speed_range=MOVING_SPEED_RANGE if args.moving else (0.0, 0.0))
            t0 = time.perf_counter()
            instances, rejected = sample_strict(rng, arm, sampling, args.episodes)
            extra["sampling_seconds"] = time.perf_counter() - t0
            extra["rejected_draws"] = rejected
            extra["infeasible_share"] = rejected / (rejected + args.episodes)
            extra["sampling"] = asdict(sampling)
            job = RolloutJob("strict", link_lengths, config, instances, frames, base_keepout(instances))
        t0 = time.perf_counter()
        results = run_rollout(job, workers)
        wall = time.perf_counter() - t0
        extra.update(frames=frames, workers=workers, controller_config=asdict(config))
        return Evaluation({"random": results}, wall, extra)

    config = controller_config(args, scenario_is_random=False)
    frames = args.frames if args.frames is not None else REPORT_FRAMES
    names = list(NAMED_SCENARIOS) if args.scenario == "all" else [args.scenario]
    out: dict[str, EpisodeResults] = {}
    wall = 0.0
    for name in names:
        instance = stack_instances([NAMED_SCENARIOS[name]], name)
        job = RolloutJob("strict", link_lengths, config, instance, frames, base_keepout(instance))
        t0 = time.perf_counter()
        out[name] = run_rollout(job, 1)
        wall += time.perf_counter() - t0
    extra.update(frames=frames, workers=1, controller_config=asdict(config))
    return Evaluation(out, wall, extra)


def run_policy(args: argparse.Namespace, arm: PlanarArm) -> Evaluation:
    """Any policy (``baseline``, ``random``, a saved model) on the vector env: the same seeded episodes for all.

    Episode ``j`` of sub-env ``i`` comes from the generator seeded ``seed + i``, whatever the policy does, so two
    policies evaluated with the same ``--seed``, ``--episodes`` and ``--n-envs`` meet the same goals, starts and
    obstacle motions. ``--protocol report`` runs the env's ``random_report`` scenario: the Table-1 distribution,
    unfiltered, scored with the strict metric (exact segment clearance, success on first arrival).
    """
    policy = resolve_policy(args.policy, args.seed)
    if args.policy == "baseline":
        policy.env_kwargs["controller"] = controller_config(args, scenario_is_random=args.scenario == "random")
    extra: dict[str, Any] = {"policy_name": policy.name,
                             "policy_env_kwargs": {k: v for k, v in policy.env_kwargs.items() if k != "controller"}}
    if args.scenario == "random":
        frames = args.frames if args.frames is not None else RANDOM_FRAMES
        if args.protocol == "report":
            episode_kwargs: dict[str, Any] = {"scenario": "random_report"}
        else:
            speed = MOVING_SPEED_RANGE if args.moving else (0.0, 0.0)
            episode_kwargs = {"scenario": "random", "obstacle_speed_range": speed}
        blocks = {"random": (episode_kwargs, args.episodes)}
    else:
        frames = args.frames if args.frames is not None else REPORT_FRAMES
        names = list(NAMED_SCENARIOS) if args.scenario == "all" else [args.scenario]
        blocks = {name: ({"scenario": name}, 1) for name in names}
    out: dict[str, EpisodeResults] = {}
    wall = 0.0
    infeasible = 0
    for name, (episode_kwargs, n_episodes) in blocks.items():
        env_kwargs = {**policy.env_kwargs, **episode_kwargs, "max_episode_steps": frames}
        run = run_episodes(policy.predict, n_episodes, args.seed, env_kwargs, n_envs=args.n_envs)
        out[name] = run.results
        wall += run.wall_seconds
        infeasible += run.infeasible_draws
    if args.scenario == "random" and args.protocol == "strict":
        extra["rejected_draws"] = infeasible
        extra["infeasible_share"] = infeasible / (infeasible + args.episodes)
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    settings = RedundantAvoidVectorEnv(num_envs=1, **policy.env_kwargs, **episode_kwargs).settings
    if args.scenario == "random" and args.protocol == "strict":
        extra["sampling"] = asdict(settings.sampling)
    extra.update(frames=frames, workers=1, n_envs=min(args.n_envs, args.episodes), engine="env",
                 controller_config=asdict(settings.controller_config))
    return Evaluation(out, wall, extra)


def choose_runner(args: argparse.Namespace) -> Callable[[argparse.Namespace, PlanarArm], Evaluation]:
    """``rollout``: the baseline on the batched rollouts (Table 1 exactly as the report counted, or the report's
    controller, whose unlimited joint speed the env would cap); ``env``: any policy on the vector env."""
    engine = args.engine
    if engine == "auto":
        table1 = args.scenario == "random" and args.protocol == "report"
        engine = "rollout" if args.policy == "baseline" and (table1 or args.controller == "report") else "env"
    return run_baseline if engine == "rollout" else run_policy


# ----------------------------------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------------------------------


def _json_safe(value: Any) -> Any:
    """Strict JSON: non-finite floats become ``None``; numpy scalars and tuples become plain values."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value


def _fmt(value: object, digits: int = 3) -> str:
    if isinstance(value, float):
        return f"{value:.{digits}f}" if np.isfinite(value) else ("n/a" if np.isnan(value) else "inf")
    return str(value)


def markdown_table1(summary: dict[str, Any], with_report: bool) -> list[str]:
    n = summary["episodes"]
    table = summary["table"]
    head = "| collision | EE didn't reach goal | meaning | ours | ours % |"
    rule = "|---|---|---|---:|---:|"
    if with_report:
        head += " report | report % |"
        rule += "---:|---:|"
    lines = [head, rule]
    for key, collision, not_reached, meaning in TABLE_ROWS:
        row = f"| {collision} | {not_reached} | {meaning} | {table[key]} | {100 * table[key] / n:.2f} % |"
        if with_report:
            count, percent = REPORT_TABLE1[key]
            row += f" {count} | {percent:.2f} % |"
        lines.append(row)
    total = f"| **Total** | | | {n} | 100.00 % |"
    lines.append(total + (" 5000 | 100.00 % |" if with_report else ""))
    return lines


def markdown_metrics(summary: dict[str, Any]) -> list[str]:
    return [
        "| success rate | collision rate | not reached rate | mean min clearance | mean steps to goal "
        "| mean EE path length | joint-velocity smoothness (RMS Δq̇) |",
        "|---:|---:|---:|---:|---:|---:|---:|",
        f"| {summary['success_rate']:.4f} | {summary['collision_rate']:.4f} | {summary['not_reached_rate']:.4f} "
        f"| {_fmt(summary['mean_min_clearance'])} | {_fmt(summary['mean_steps_to_goal'], 1)} "
        f"| {_fmt(summary['mean_path_length'])} | {_fmt(summary['mean_smoothness'], 4)} |",
    ]


def markdown_scenarios(rows: dict[str, EpisodeResults]) -> list[str]:
    lines = [
        "| scenario | success | collided | reached | min clearance | steps to goal | final distance "
        "| EE path length | smoothness |",
        "|---|:-:|:-:|:-:|---:|---:|---:|---:|---:|",
    ]
    for name, r in rows.items():
        steps = int(r.steps_to_goal[0])
        lines.append(
            f"| {name} | {bool(r.success[0])} | {bool(r.collided[0])} | {bool(r.reached[0])} "
            f"| {_fmt(float(r.min_clearance[0]))} | {steps if steps >= 0 else 'n/a'} "
            f"| {_fmt(float(r.final_distance[0]))} | {_fmt(float(r.path_length[0]))} "
            f"| {_fmt(float(r.smoothness[0]), 4)} |"
        )
    return lines


def build_outputs(args: argparse.Namespace, evaluation: Evaluation) -> tuple[dict[str, Any], str]:
    combined = _concatenate(list(evaluation.results.values()))
    summary = combined.summary()
    config = {
        "policy": args.policy,
        "scenario": args.scenario,
        "protocol": args.protocol if args.scenario == "random" else "strict (named scenario)",
        "episodes_requested": args.episodes if args.scenario == "random" else None,
        "seed": args.seed,
        "controller": args.controller,
        "alpha": evaluation.extra["controller_config"]["alpha"],
        "constant_lambda": args.constant_lambda,
        "moving": args.moving,
        "frames": evaluation.extra["frames"],
        "workers": evaluation.extra["workers"],
        "controller_config": evaluation.extra["controller_config"],
    }
    for key in ("sampling", "engine", "n_envs", "policy_name", "policy_env_kwargs"):
        if key in evaluation.extra:
            config[key] = evaluation.extra[key]
    config.setdefault("engine", "rollout")
    if args.scenario == "random" and args.protocol == "strict":
        config["base_keepout_margin"] = BASE_KEEPOUT
    record: dict[str, Any] = dict(summary)
    record["config"] = config
    if "infeasible_share" in evaluation.extra:
        record["infeasible_share"] = evaluation.extra["infeasible_share"]
        record["rejected_draws"] = evaluation.extra["rejected_draws"]
    if "infeasible_instances" in evaluation.extra:
        record["infeasible_instances"] = evaluation.extra["infeasible_instances"]
        record["infeasible_instance_share"] = evaluation.extra["infeasible_instances"] / summary["episodes"]
    with_report = args.scenario == "random" and args.protocol == "report"
    if with_report:
        record["report_table1"] = {key: {"count": c, "percent": p} for key, (c, p) in REPORT_TABLE1.items()}
    if args.scenario != "random":
        record["scenarios"] = {name: r.summary() | {"final_distance": float(r.final_distance[0]),
                                                    "steps_to_goal": int(r.steps_to_goal[0])}
                               for name, r in evaluation.results.items()}
    record["wall_seconds"] = evaluation.wall_seconds
    if "sampling_seconds" in evaluation.extra:
        record["sampling_seconds"] = evaluation.extra["sampling_seconds"]

    alpha_note = f", alpha {config['alpha']}" if args.controller == "report" or args.constant_lambda else ""
    if args.scenario == "random":
        moving = ", moving obstacles" if args.moving else ""
        title = (f"## {args.policy} ({args.controller} controller{alpha_note}) — random, {args.protocol} protocol"
                 f"{moving}: {summary['episodes']} episodes x {config['frames']} frames, seed {args.seed}")
    else:
        title = (f"## {args.policy} ({args.controller} controller{alpha_note}) — named scenario"
                 f"{'s' if args.scenario == 'all' else ''}, strict metrics, {config['frames']} frames")
    lines = [title, ""]
    if args.scenario != "random":
        lines += markdown_scenarios(evaluation.results) + [""]
    lines += markdown_table1(summary, with_report) + [""] + markdown_metrics(summary) + [""]
    if "infeasible_share" in record:
        rejected = record["rejected_draws"]
        sampling = f" (sampling {record['sampling_seconds']:.2f} s)" if "sampling_seconds" in record else ""
        lines.append(f"Infeasible draws rejected: {rejected} / {rejected + summary['episodes']} "
                     f"= {100 * record['infeasible_share']:.2f} %{sampling}")
    if "infeasible_instances" in record:
        lines.append(f"Infeasible instances by the strict criteria (kept, as the report did): "
                     f"{record['infeasible_instances']} / {summary['episodes']} "
                     f"= {100 * record['infeasible_instance_share']:.2f} %")
    lines.append(f"Rollout wall time: {evaluation.wall_seconds:.2f} s ({config['workers']} worker"
                 f"{'s' if config['workers'] > 1 else ''})")
    return record, "\n".join(lines)


# ----------------------------------------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------------------------------------


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _alpha(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (np.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"alpha must be finite and >= 0, got {value}")
    return value


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description="Evaluate a policy on the redundant-arm obstacle-avoidance task (the report's Table 1).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--policy", default="baseline",
                        help="'baseline' (the analytic controller), 'look_ahead_filter' (it plus a hand-written "
                             "one-step safety filter), 'random', or a saved SB3 model (.zip or run folder of "
                             "scripts/train_ppo.py)")
    parser.add_argument("--engine", default="auto", choices=ENGINES,
                        help="'rollout': the baseline's batched rollouts (Table 1 as the report counted it); "
                             "'env': any policy on the vector env; 'auto': rollout for the baseline's Table 1 "
                             "and the report controller, env otherwise")
    parser.add_argument("--n-envs", type=_positive_int, default=64, help="sub-envs of the vector env (engine env)")
    parser.add_argument("--scenario", default="random", choices=SCENARIO_CHOICES,
                        help="'random' (a protocol's random instances), a named scenario, or 'all' named ones")
    parser.add_argument("--protocol", default="report", choices=PROTOCOLS,
                        help="random instances: the report's Table-1 protocol or our strict one")
    parser.add_argument("--episodes", type=_positive_int, default=5000, help="random episodes")
    parser.add_argument("--seed", type=int, default=0, help="seed of numpy.random.default_rng")
    parser.add_argument("--controller", default="default", choices=CONTROLLERS,
                        help="'report': ControllerConfig.report(alpha); 'default': ControllerConfig()")
    parser.add_argument("--alpha", type=_alpha, default=None,
                        help="constant lambda of the report controller (default 1.5 random, 1.0 named)")
    parser.add_argument("--constant-lambda", action="store_true",
                        help="default controller with a constant lambda = --alpha instead of the smooth one")
    parser.add_argument("--controller-option", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a ControllerConfig field of the default controller, e.g. "
                             "priority=ee_first or checked_points=every_link (repeatable)")
    parser.add_argument("--moving", action="store_true",
                        help="strict protocol: moving obstacles (speed 0.05-0.2 per step, base keep-out)")
    parser.add_argument("--frames", type=_positive_int, default=None,
                        help="frames per episode (default 200 random, 100 named as the report)")
    parser.add_argument("--workers", type=_positive_int, default=None,
                        help="worker processes of the rollout (default: CPUs, at most 8; 1 below 1000 episodes)")
    parser.add_argument("--json", type=Path, default=None, help="write the summary as JSON here")
    parser.add_argument("--markdown", type=Path, default=None, help="write the Markdown report here")
    return parser


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = make_parser()
    args = parser.parse_args(argv)
    if args.policy not in POLICY_NAMES and not Path(args.policy).exists():
        parser.error(f"--policy must be one of {POLICY_NAMES} or the path of a saved model; {args.policy!r} "
                     "does not exist")
    if args.policy != "baseline" and (args.controller != "default" or args.constant_lambda):
        parser.error("--controller/--constant-lambda configure the baseline only (its analytic controller)")
    if args.engine == "rollout" and args.policy != "baseline":
        parser.error("--engine rollout runs the baseline only; other policies need the env engine")
    args.controller_options = {}
    for item in args.controller_option:
        field_name, _, text = item.partition("=")
        if not text:
            parser.error(f"--controller-option takes FIELD=VALUE, got {item!r}")
        try:
            value: Any = json.loads(text)
        except json.JSONDecodeError:
            value = text
        args.controller_options[field_name] = value
    if args.controller_options and args.controller != "default":
        parser.error("--controller-option changes the default controller only")
    try:
        ControllerConfig().with_(**args.controller_options)
    except (ValueError, TypeError) as error:
        parser.error(f"--controller-option: {error}")
    if args.constant_lambda and args.controller != "default":
        parser.error("--constant-lambda only applies to --controller default (the report controller's lambda is "
                     "always the constant --alpha)")
    if args.moving and not (args.scenario == "random" and args.protocol == "strict"):
        parser.error("--moving only applies to --scenario random --protocol strict (the report protocol's "
                     "obstacles are static; named scenarios fix their own motion)")
    if args.alpha is not None and args.controller == "default" and not args.constant_lambda:
        print("note: --alpha is ignored by the default controller (smooth lambda); add --constant-lambda to use "
              "it", file=sys.stderr)
    return args


def main(argv: Sequence[str] | None = None) -> int:
    t_start = time.perf_counter()
    args = parse_args(argv)
    arm = PlanarArm()
    evaluation = choose_runner(args)(args, arm)
    record, markdown = build_outputs(args, evaluation)
    record["total_seconds"] = time.perf_counter() - t_start
    markdown += f"\nTotal time (sampling, rollout, output; imports excluded): {record['total_seconds']:.2f} s"
    print(markdown)
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(markdown + "\n")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(_json_safe(record), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
