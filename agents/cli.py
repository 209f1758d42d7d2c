"""The command line: ``redundant-avoid evaluate|compare|ablation|demo|record-video|train|bench|convert ...``.

Each command is ``<name>_main(argv) -> int`` over the library (:func:`agents.evaluation.harness.evaluate`,
:func:`agents.policies.registry.resolve_policy`, :mod:`agents.evaluation.video`, :mod:`agents.training.train`); the
files under ``scripts/``
call them, so ``python scripts/evaluate.py ...`` and ``redundant-avoid evaluate ...`` are the same program.
Every option a command takes is in its ``--help``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ablation_main", "bench_main", "compare_main", "convert_main", "demo_main", "evaluate_main", "main",
           "plot_learning_curves_main", "record_video_main", "train_main"]

TRUST_PICKLE_HELP = ("allow loading a Stable-Baselines3 .zip/.pkl: these are pickles and a crafted one runs code "
                     "on load; only for files you trust (shipped models and finished runs load pickle-free)")
POLICY_HELP = ("a registered policy ({names}) or the path of a saved model: a policy folder (redundant-avoid/"
               "mlp-v1: models/NAME, a finished train run, an RLlib export) or, with --trust-pickle, an SB3 .zip")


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


def parse_assignments(items: Sequence[str], option: str) -> dict[str, Any]:
    """``NAME=VALUE`` items (VALUE as JSON, else the text) as a dict; ``ValueError`` naming ``option``."""
    out: dict[str, Any] = {}
    for item in items:
        name, _, text = item.partition("=")
        if not name or not text:
            raise ValueError(f"{option} takes NAME=VALUE, got {item!r}")
        try:
            out[name] = json.loads(text)
        except json.JSONDecodeError:
            out[name] = text
    return out


def _policy_names() -> str:
    from agents.policies.registry import registered_policies

    return ", ".join(registered_policies())


# ----------------------------------------------------------------------------------------------------------
# evaluate
# ----------------------------------------------------------------------------------------------------------


def _level_ids() -> tuple[str, ...]:
    from redundant_avoid_env import LEVEL_IDS

    return LEVEL_IDS


def add_evaluation_options(parser: argparse.ArgumentParser, single_policy: bool = True) -> None:
    """The options of :func:`agents.evaluation.harness.evaluate` (shared by ``evaluate`` and ``compare``)."""
    from agents.evaluation.harness import CONTROLLERS, ENGINES, PROTOCOLS, SCENARIO_CHOICES

    if single_policy:
        parser.add_argument("--policy", default="baseline", help=POLICY_HELP.format(names=_policy_names()))
        parser.add_argument("--engine", default="auto", choices=ENGINES,
                            help="'rollout': the baseline's batched rollouts (Table 1 as the report counted it); "
                                 "'env': any policy on the vector env; 'auto': rollout for the baseline's Table 1 "
                                 "and the report controller, env otherwise")
    parser.add_argument("--n-envs", type=_positive_int, default=64, help="sub-envs of the vector env (engine env)")
    parser.add_argument("--scenario", default="random", choices=SCENARIO_CHOICES,
                        help="'random' (a protocol's random instances), 'trap' (obstacles in the way: level 1, strict "
                             "metric), a named scenario, or 'all' named ones")
    parser.add_argument("--env-id", default=None, choices=_level_ids(),
                        help="a registered difficulty level: its env arguments and max_episode_steps fix the "
                             "episodes (strict metric); not with --scenario/--protocol/--moving/--frames")
    parser.add_argument("--protocol", default="report", choices=PROTOCOLS,
                        help="random instances: the report's Table-1 protocol or our strict one")
    parser.add_argument("--episodes", type=_positive_int, default=5000, help="random episodes")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episodes")
    parser.add_argument("--controller", default="default", choices=CONTROLLERS,
                        help="'report': ControllerConfig.report(alpha); 'default': ControllerConfig() (baseline only)")
    parser.add_argument("--alpha", type=_alpha, default=None,
                        help="constant lambda of the report controller (default 1.5 random, 1.0 named)")
    parser.add_argument("--constant-lambda", action="store_true",
                        help="default controller with a constant lambda = --alpha instead of the smooth one")
    parser.add_argument("--controller-option", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a ControllerConfig field of the default controller, e.g. "
                             "priority=ee_first or checked_points=every_link (repeatable)")
    parser.add_argument("--moving", action="store_true",
                        help="strict protocol or trap: moving obstacles (speed 0.05-0.2 per step, base keep-out)")
    parser.add_argument("--certify", action="store_true",
                        help="also run the planner's feasibility oracle on every random/trap episode and report "
                             "success over the certified-solvable ones (slow: ~0.1-1 s per episode)")
    parser.add_argument("--frames", type=_positive_int, default=None,
                        help="frames per episode (default 200 random, 100 named as the report)")
    parser.add_argument("--workers", type=_positive_int, default=None,
                        help="worker processes (rollout engine: default CPUs, at most 8, 1 below 1000 episodes; env "
                             "engine: default 1, the sub-envs split into blocks, each episode as in the serial run)")
    parser.add_argument("--deterministic", action=argparse.BooleanOptionalAction, default=None,
                        help="a model acts by its mean action (--deterministic) or samples its Gaussian from the "
                             "seed (--no-deterministic); default: its config.json's choice. Models only")
    parser.add_argument("--env", action="append", default=[], metavar="NAME=VALUE",
                        help="an env argument (JSON value), e.g. link_lengths=[3,3,3,3] or n_obstacles=3 "
                             "(repeatable)")
    parser.add_argument("--trust-pickle", action="store_true", help=TRUST_PICKLE_HELP)
    parser.add_argument("--json", type=Path, default=None, help="write the summary as JSON here")
    parser.add_argument("--markdown", type=Path, default=None, help="write the Markdown report here")


def evaluation_kwargs(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, Any]:
    """:func:`~agents.evaluation.harness.evaluate` keywords from parsed options; bad combinations are parser errors."""
    from agents.evaluation.harness import EvaluationSettings

    try:
        options = parse_assignments(args.controller_option, "--controller-option")
        env_kwargs = parse_assignments(args.env, "--env")
    except ValueError as error:
        parser.error(str(error))
    kwargs = dict(episodes=args.episodes, seed=args.seed, scenario=args.scenario, protocol=args.protocol,
                  controller=args.controller, alpha=args.alpha, constant_lambda=args.constant_lambda,
                  controller_options=options, moving=args.moving, frames=args.frames, workers=args.workers,
                  n_envs=args.n_envs, trust_pickle=args.trust_pickle, certify=args.certify)
    if args.deterministic is not None:
        kwargs["deterministic"] = args.deterministic
    if args.env_id is not None:
        kwargs["env_id"] = args.env_id
    if hasattr(args, "engine"):
        kwargs["engine"] = args.engine
    policy = getattr(args, "policy", "baseline")
    try:
        # compare checks --deterministic per policy (it applies to its model paths only).
        checked = {k: v for k, v in kwargs.items() if k != "deterministic" or hasattr(args, "policy")}
        EvaluationSettings(policy, **checked, env_kwargs=env_kwargs)
    except ValueError as error:
        parser.error(str(error))
    if args.alpha is not None and args.controller == "default" and not args.constant_lambda:
        print("note: --alpha is ignored by the default controller (smooth lambda); add --constant-lambda to use "
              "it", file=sys.stderr)
    return {**kwargs, **env_kwargs}


def evaluate_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="redundant-avoid evaluate",
        description="Evaluate a policy on the redundant-arm obstacle-avoidance task (the report's Table 1). See "
                    "agents.evaluation.harness for what runs.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_evaluation_options(parser)
    return parser


def _check_policy(parser: argparse.ArgumentParser, policy: str) -> None:
    from agents.policies.registry import registered_policies

    if policy not in registered_policies() and not Path(policy).exists():
        parser.error(f"--policy must be one of {registered_policies()} or the path of a saved model; {policy!r} "
                     "does not exist")


def evaluate_main(argv: Sequence[str] | None = None) -> int:
    from agents.evaluation.harness import evaluate

    parser = evaluate_parser()
    args = parser.parse_args(argv)
    _check_policy(parser, args.policy)
    kwargs = evaluation_kwargs(parser, args)
    try:
        report = evaluate(args.policy, **kwargs)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(report.to_markdown())
    report.write(args.json, args.markdown)
    return 0


# ----------------------------------------------------------------------------------------------------------
# compare and ablation
# ----------------------------------------------------------------------------------------------------------


def compare_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="redundant-avoid compare",
        description="Several policies side by side on the same seeded episodes (the env engine: sub-env i of "
                    "--n-envs is seeded seed + i): a Markdown table, JSON and a bar chart.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--policies", nargs="+", required=True, help=POLICY_HELP.format(names=_policy_names()))
    parser.add_argument("--png", type=Path, default=None, help="write a bar chart here (needs matplotlib)")
    add_evaluation_options(parser, single_policy=False)
    return parser


def compare(policies: Sequence[Any], **kwargs: Any) -> dict[str, dict[str, Any]]:
    """``{policy: JSON record}``, every policy on the env engine with the same ``evaluate`` keywords
    (``deterministic`` applies to the model paths; a registered policy acts as it is)."""
    from agents.evaluation.harness import evaluate
    from agents.policies.registry import registered_policies

    named = set(registered_policies())
    return {str(policy): evaluate(policy, engine="env", **({k: v for k, v in kwargs.items() if k != "deterministic"}
                                                          if str(policy) in named else kwargs)).record
            for policy in policies}


def compare_main(argv: Sequence[str] | None = None) -> int:
    from agents.evaluation.reports import bar_chart, markdown_comparison, to_json, write_text

    parser = compare_parser()
    args = parser.parse_args(argv)
    for policy in args.policies:
        _check_policy(parser, policy)
    kwargs = evaluation_kwargs(parser, args)
    if any(p != "baseline" for p in args.policies) and (args.controller != "default" or args.constant_lambda):
        parser.error("--controller/--constant-lambda configure the baseline only (its analytic controller)")
    try:
        rows = compare(args.policies, **kwargs)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    first = next(iter(rows.values()))["config"]
    where = first["protocol"] if first.get("env_id") else f"{first['scenario']} / {first['protocol']}"
    title = (f"{where}{' / moving' if first.get('moving') else ''}: "
             f"{first.get('episodes_requested') or len(first)} episodes, seed {first['seed']}")
    text = f"## {title}\n\n{markdown_comparison(rows)}"
    print(text)
    write_text(args.markdown, text)
    write_text(args.json, to_json(rows))
    if args.png is not None:
        bar_chart(rows, args.png, title)
    return 0


ABLATION_VARIANTS: dict[str, dict[str, Any]] = {
    "default": {},
    "avoid_task=full (2-D task, the report's)": {"avoid_task": "full"},
    "priority=ee_first (eq. 6)": {"priority": "ee_first"},
    "unilateral=false (equality task)": {"unilateral": False},
    "avoid_speed_mode=constant (0.2)": {"avoid_speed_mode": "constant"},
    "lambda_mode=constant (alpha 1)": {"lambda_mode": "constant"},
    "ee_in_null_space=optimal": {"ee_in_null_space": "optimal"},
    "checked_points=every_link": {"checked_points": "every_link"},
    "checked_points=joints_and_midpoints": {"checked_points": "joints_and_midpoints"},
    "obstacle_feedforward=false": {"obstacle_feedforward": False},
}


def ablation_main(argv: Sequence[str] | None = None) -> int:
    from agents.evaluation.harness import evaluate
    from agents.evaluation.reports import rate_intervals, to_json, write_text

    parser = argparse.ArgumentParser(
        prog="redundant-avoid ablation",
        description="Each ControllerConfig switch against the default, on the strict protocol (static and moving "
                    "obstacles); every variant meets the same seeded episodes.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--episodes", type=_positive_int, default=2000, help="episodes per cell")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episodes")
    parser.add_argument("--n-envs", type=_positive_int, default=64, help="sub-envs of the vector env")
    parser.add_argument("--markdown", type=Path, default=None, help="write the table here")
    parser.add_argument("--json", type=Path, default=None, help="write every cell's summary as JSON here")
    args = parser.parse_args(argv)
    rows: dict[str, dict[str, dict]] = {}
    for label, options in ABLATION_VARIANTS.items():
        rows[label] = {}
        for setting, moving in (("static", False), ("moving", True)):
            report = evaluate("baseline", args.episodes, args.seed, protocol="strict", moving=moving,
                              controller_options=options, engine="env", n_envs=args.n_envs)
            rows[label][setting] = report.record
        print(label, {s: (r["success_rate"], r["collision_rate"]) for s, r in rows[label].items()}, flush=True)
    lines = [
        f"Strict protocol, {args.episodes} episodes per cell, seed {args.seed} "
        "(`redundant-avoid ablation`): success [Wilson 95 %] / collision / not reached.",
        "",
        "| controller | static obstacle | moving obstacle (0.05–0.2 per step) |",
        "|---|---|---|",
    ]
    for label, cells in rows.items():
        text = []
        for c in (cells["static"], cells["moving"]):
            lo, hi = rate_intervals(c)["success_rate_ci95"]
            text.append(f"{100 * c['success_rate']:.2f} [{100 * lo:.2f}, {100 * hi:.2f}] / "
                        f"{100 * c['collision_rate']:.2f} / {100 * c['not_reached_rate']:.2f} %")
        lines.append(f"| {label} | {text[0]} | {text[1]} |")
    table = "\n".join(lines)
    print(table)
    write_text(args.markdown, table)
    write_text(args.json, to_json(rows))
    return 0


# ----------------------------------------------------------------------------------------------------------
# record-video and demo
# ----------------------------------------------------------------------------------------------------------


def record_video_parser() -> argparse.ArgumentParser:
    from agents.evaluation.video import DEFAULT_NAME
    from redundant_avoid_env.scenarios import SCENARIO_NAMES
    from redundant_avoid_env.task import ACTION_MODES

    parser = argparse.ArgumentParser(
        prog="redundant-avoid record-video",
        description="Record episodes of RedundantAvoid-v0 as MP4 (libx264, yuv420p) and small GIFs; runs headless. "
                    "Episode k uses seed --seed + k; files are named --name + .mp4/.gif.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--scenario", nargs="+", default=["moving_crossing"], metavar="NAME",
                        help=f"one or more of {', '.join(SCENARIO_NAMES)}, or 'all' (every named scenario), or a "
                             "registered level id (RedundantAvoidLevel1-v0 ...: its episodes)")
    parser.add_argument("--policy", default="baseline", help=POLICY_HELP.format(names=_policy_names()))
    parser.add_argument("--out", type=Path, default=Path("videos"), help="output folder (created)")
    parser.add_argument("--action-mode", choices=ACTION_MODES, default=None,
                        help="action mode of a policy that has several (baseline: residual with zero actions, or "
                             "joint_velocity with NullSpacePolicy), or of a model without a config.json")
    parser.add_argument("--n-obstacles", type=int, default=None, help="obstacle slots (default: the policy's/env's)")
    parser.add_argument("--seed", type=int, default=0, help="seed of episode 0; episode k uses seed + k")
    parser.add_argument("--episodes", type=_positive_int, default=1, help="episodes per scenario")
    parser.add_argument("--fps", type=_positive_int, default=20, help="frames per second")
    parser.add_argument("--max-steps", type=_positive_int, default=None,
                        help="truncate episodes (default: the env's 200)")
    parser.add_argument("--gif", action=argparse.BooleanOptionalAction, default=True, help="write a GIF")
    parser.add_argument("--mp4", action=argparse.BooleanOptionalAction, default=True, help="write an MP4")
    parser.add_argument("--gif-size", type=_positive_int, default=300, help="GIF size in pixels")
    parser.add_argument("--gif-every", type=_positive_int, default=2, help="keep every k-th frame in the GIF")
    parser.add_argument("--name", default=DEFAULT_NAME,
                        help="file name template without extension; fields {scenario} {policy} {episode} {seed}")
    parser.add_argument("--trust-pickle", action="store_true", help=TRUST_PICKLE_HELP)
    return parser


def record_video_main(argv: Sequence[str] | None = None) -> int:
    from agents.evaluation.video import output_stem, record
    from agents.policies.registry import resolve_policy
    from redundant_avoid_env import LEVEL_IDS
    from redundant_avoid_env.scenarios import NAMED_SCENARIOS, SCENARIO_NAMES

    parser = record_video_parser()
    args = parser.parse_args(argv)
    scenarios = list(NAMED_SCENARIOS) if args.scenario == ["all"] else args.scenario
    unknown = [s for s in scenarios if s not in SCENARIO_NAMES and s not in LEVEL_IDS]
    if unknown:
        parser.error(f"unknown scenario(s) {unknown}; choose from {', '.join(SCENARIO_NAMES)}, 'all' or a level id "
                     f"({', '.join(LEVEL_IDS)})")
    if not (args.mp4 or args.gif):
        parser.error("--no-mp4 and --no-gif together would write nothing")
    try:
        output_stem(args.name, "s", "p", 0, 0)
        policy = resolve_policy(args.policy, args.seed, action_mode=args.action_mode, trust_pickle=args.trust_pickle)
        if args.n_obstacles is not None:
            policy.env_kwargs.setdefault("n_obstacles", args.n_obstacles)
        for scenario in scenarios:
            record(scenario, policy, args.out, seed=args.seed, episodes=args.episodes, fps=args.fps, mp4=args.mp4,
                   gif=args.gif, gif_size=args.gif_size, gif_every=args.gif_every, name=args.name,
                   max_steps=args.max_steps)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def demo_main(argv: Sequence[str] | None = None) -> int:
    """The demo: baseline, planner and the best learned policy side by side (:mod:`agents.evaluation.demo`)."""
    from agents.evaluation.demo import demo_main as run

    return run(argv)


# ----------------------------------------------------------------------------------------------------------
# train, convert, plots, bench
# ----------------------------------------------------------------------------------------------------------


def train_main(argv: Sequence[str] | None = None) -> int:
    from agents.training.train import main as train

    train(argv)
    return 0


def convert_main(argv: Sequence[str] | None = None) -> int:
    from agents.training.sb3 import convert_sb3

    parser = argparse.ArgumentParser(
        prog="redundant-avoid convert",
        description="Convert a Stable-Baselines3 PPO, SAC or TQC model (.zip + vecnormalize.pkl + config.json) into "
                    "the pickle-free redundant-avoid/mlp-v1 format. Unpickles the SB3 files once: --trust-pickle.")
    parser.add_argument("model", type=Path, help="an SB3 model .zip or a run folder holding model.zip")
    parser.add_argument("--out", type=Path, default=None, help="policy folder to write (default: the model's)")
    parser.add_argument("--trust-pickle", action="store_true", help=TRUST_PICKLE_HELP)
    acting = parser.add_mutually_exclusive_group()
    acting.add_argument("--stochastic", dest="deterministic", action="store_false", default=None,
                        help="the folder deploys the policy sampled (config.json deterministic: false)")
    acting.add_argument("--deterministic", dest="deterministic", action="store_true",
                        help="the folder deploys the mean action (default: as the run was trained)")
    args = parser.parse_args(argv)
    try:
        print(convert_sb3(args.model, args.out, trust_pickle=args.trust_pickle, deterministic=args.deterministic))
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


def plot_learning_curves_main(argv: Sequence[str] | None = None) -> int:
    from agents.training.sb3 import read_learning_curve

    parser = argparse.ArgumentParser(
        prog="redundant-avoid plot-learning-curves",
        description="Success and collision rate vs timesteps of several training runs on one figure (each run "
                    "folder's learning_curve.csv).")
    parser.add_argument("runs", nargs="+", type=Path, help="run folders (or learning_curve.csv files)")
    parser.add_argument("--labels", nargs="*", default=None, help="legend labels (default: the folder names)")
    parser.add_argument("--out", type=Path, required=True, help="PNG file to write")
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = args.labels or [run.name for run in args.runs]
    if len(labels) != len(args.runs):
        parser.error(f"--labels gives {len(labels)} labels for {len(args.runs)} runs")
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
    fig.suptitle("PPO on RedundantAvoid-v0 (fixed seeded evaluation set of train_ppo)", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    plt.close(fig)
    print(args.out)
    return 0


def bench_main(argv: Sequence[str] | None = None) -> int:
    from agents.evaluation.benchmarks import bench_env_main

    return bench_env_main(argv, prog="redundant-avoid bench")


def warm_cache_main(argv: Sequence[str] | None = None) -> int:
    """Compile the numba kernels ahead of time into the package's cache (:func:`redundant_avoid_env.warm.main`)."""
    from redundant_avoid_env.warm import main as warm_main

    return warm_main(argv)


COMMANDS: dict[str, tuple[Callable[[Sequence[str] | None], int], str]] = {
    "evaluate": (evaluate_main, "evaluate a policy (Table 1, strict protocol, named scenarios)"),
    "compare": (compare_main, "several policies side by side on the same seeded episodes"),
    "ablation": (ablation_main, "each controller switch against the default"),
    "demo": (demo_main, "baseline, planner and the best learned policy side by side, with videos"),
    "record-video": (record_video_main, "MP4/GIF of episodes under any policy"),
    "train": (train_main, "train PPO (Stable-Baselines3) into a run folder"),
    "convert": (convert_main, "convert an SB3 model into the pickle-free mlp-v1 format (--trust-pickle)"),
    "plot-learning-curves": (plot_learning_curves_main, "learning curves of several runs on one figure"),
    "bench": (bench_main, "steps per second against Reacher-v5 (the env's benchmark)"),
    "warm-cache": (warm_cache_main, "compile the numba kernels into the package's cache (fast first make)"),
}


def main(argv: Sequence[str] | None = None) -> int:
    """``redundant-avoid COMMAND [options]``; ``redundant-avoid COMMAND --help`` lists a command's options."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        width = max(map(len, COMMANDS))
        lines = [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
        print("usage: redundant-avoid COMMAND [options]   (COMMAND --help for its options)\n\ncommands:\n"
              + "\n".join(lines), file=sys.stdout if argv[:1] in (["-h"], ["--help"]) else sys.stderr)
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    command, _ = COMMANDS[argv[0]]
    return int(command(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
