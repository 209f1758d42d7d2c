"""Train PPO (Stable-Baselines3) on ``RedundantAvoid-v0``, in ``residual`` or ``joint_velocity`` action mode.

Examples::

    redundant-avoid train --action-mode residual --total-timesteps 2000000 --seed 0 --out runs/ppo_residual
    redundant-avoid train --action-mode joint_velocity --n-envs 16 --hp n_steps=512 --hp ent_coef=0.001 \\
        --hp env_kwargs.n_obstacles=3 --out runs/ppo_jv_k3
    # continue a run from a checkpoint, up to 4M steps in total (same --out, same hyperparameters):
    redundant-avoid train --action-mode residual --total-timesteps 4000000 --out runs/ppo_residual \\
        --resume runs/ppo_residual/checkpoints/rl_model_2000000_steps.zip
    # draw runs/ppo_residual/learning_curve.png from its learning_curve.csv:
    redundant-avoid train --plot runs/ppo_residual

Hyperparameters come from ``hyperparams/ppo.yml`` (rl-baselines3-zoo format, entry ``RedundantAvoid-v0-<mode>``),
``--hp KEY=VALUE`` overrides them; ``--n-envs`` and ``--total-timesteps`` override ``n_envs``/``n_timesteps``.
``--total-timesteps`` is the run's total: a resumed run trains the difference (at least one full rollout; PPO
always finishes its rollout, so the final count is rounded up to a multiple of ``n_envs * n_steps``).

Writes the run folder of :class:`agents.policies.run_folder.RunFolder` into ``--out``: ``config.json`` (command line, resolved
hyperparameters, ``action_mode``, ``env_kwargs``, seeds, versions, wall time, timesteps and, at the end, the
``redundant-avoid/mlp-v1`` keys) with ``weights.safetensors`` — the final policy, pickle-free: ``--out`` is a
policy folder for ``evaluate --policy`` —, ``best/`` (the best model by eval mean reward, likewise pickle-free),
SB3's own ``model.zip`` / ``vecnormalize.pkl`` and ``checkpoints/`` (pickles: they exist to ``--resume``, which
unpickles them — resume only runs you made), ``learning_curve.csv`` / ``.png``, ``evaluations.npz``,
``progress.csv`` and TensorBoard logs in ``tb/``.
"""

from __future__ import annotations

import argparse
import platform
import shlex
import sys
import time
from collections.abc import Sequence
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies.run_folder import RunFolder
from redundant_avoid_env.scenarios import SCENARIO_NAMES
from redundant_avoid_env.task import ACTION_MODES

#: Keys of config.json that describe the exported policy, not the training run.
MLP_KEYS = ("format", "observation_dim", "action_dim", "hidden_sizes", "activation", "observation_mean",
            "observation_var", "observation_clip", "epsilon", "trained_by", "source")
DEFAULT_EVAL_FREQ = 50_000
DEFAULT_CHECKPOINT_FREQ = 200_000
DEFAULT_EVAL_EPISODES = 100
EVAL_SEED_OFFSET = 1000
TB_LOG_NAME = "PPO"


#: Options a resumed run takes from its first run's command line unless given again.
RESUMED_SETTINGS = ("env_id", "scenario", "hyperparams", "hyperparams_key", "shield", "shield_inner_output",
                    "shield_inner_scale", "stochastic", "eval_freq", "eval_episodes", "eval_envs", "eval_seed",
                    "checkpoint_freq")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        prog="redundant-avoid train",
        epilog="See the docstring of agents.training.ppo for examples and the run folder it writes.",
    )
    parser.add_argument("--action-mode", choices=ACTION_MODES, default=None,
                        help="env action mode (required, except with --plot or when --resume finds a config.json)")
    parser.add_argument("--total-timesteps", type=float, default=None,
                        help="total env steps of the run (default: n_timesteps of the hyperparameter entry)")
    parser.add_argument("--n-envs", type=int, default=None, help="parallel sub-envs (default: n_envs of the entry)")
    parser.add_argument("--seed", type=int, default=0, help="seed of PPO and of the training env (sub-env i: seed+i)")
    parser.add_argument("--scenario", choices=SCENARIO_NAMES, default="random", help="env scenario (default random)")
    parser.add_argument("--env-id", default=None, metavar="LEVEL",
                        help="train on a registered level (RedundantAvoidLevel1-v0, RedundantAvoidLevel2-v0): its "
                             "env arguments win over --scenario and env_kwargs; hyperparameter entry "
                             "LEVEL-<action-mode>, else LEVEL")
    parser.add_argument("--hyperparams", type=Path, default=None, help="YAML file (default hyperparams/ppo.yml)")
    parser.add_argument("--hyperparams-key", default=None,
                        help="entry of the YAML file (default RedundantAvoid-v0-<action-mode>)")
    parser.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE",
                        help="override a hyperparameter (YAML value; env_kwargs.NAME=VALUE for env arguments)")
    parser.add_argument("--out", type=Path, default=None, help="run folder, e.g. runs/NAME (required to train)")
    parser.add_argument("--overwrite", action="store_true",
                        help="allow training into an --out that already holds a run (without --resume)")
    parser.add_argument("--resume", type=Path, default=None, metavar="MODEL.zip",
                        help="continue training this model (a checkpoint or model.zip), with its VecNormalize stats "
                             "and the first run's --hp / --eval-env, level, shield, sampling and evaluation settings "
                             "(given ones override them). These are SB3 pickles, unpickled here: resume only runs "
                             "you made")
    parser.add_argument("--imitate", default=None, metavar="POLICY",
                        help="warm start: clone this teacher policy (any policy of agents.policies.registry, e.g. "
                             "look_ahead_filter, or a policy folder) into the actor and value before PPO fine-tunes "
                             "it (agents/training/imitation.py); the training env must have the teacher's env arguments "
                             "(look_ahead_filter: env_kwargs link_features=true and residual_gate=look_ahead)")
    parser.add_argument("--imitate-steps", type=int, default=200_000,
                        help="env steps of teacher rollouts for --imitate")
    parser.add_argument("--imitate-epochs", type=int, default=100, help="regression epochs for --imitate")
    parser.add_argument("--imitate-batch-size", type=int, default=256, help="regression minibatch for --imitate")
    parser.add_argument("--imitate-envs", type=int, default=0,
                        help="run the teacher in an env of this many sub-envs (faster for many steps; 0: the "
                             "training env)")
    parser.add_argument("--dagger", type=int, default=0, metavar="N",
                        help="with --imitate planner: N DAgger rounds after behaviour cloning (the clone acts, the "
                             "planner labels the states it visits; agents/training/imitation.py:clone_teacher)")
    parser.add_argument("--demo-episodes", type=int, default=200,
                        help="with --imitate planner: episodes of planner demonstrations (default 200)")
    parser.add_argument("--dagger-episodes", type=int, default=100, help="episodes per DAgger round (default 100)")
    parser.add_argument("--dagger-epochs", type=int, default=None,
                        help="regression epochs after each DAgger round (default --imitate-epochs)")
    parser.add_argument("--demo-workers", type=int, default=2, help="processes collecting demonstrations")
    parser.add_argument("--demo-envs", type=int, default=16, help="sub-envs per collecting process")
    parser.add_argument("--demos", type=Path, default=None, metavar="FILE.npz",
                        help="with --imitate planner: start from these recorded demonstrations (agents."
                             "demonstrations) instead of collecting them")
    parser.add_argument("--teacher-fraction", type=float, default=0.0,
                        help="DAgger's beta: share of DAgger episodes the planner acts in (default 0)")
    parser.add_argument("--imitate-lr", type=float, default=1e-3, help="Adam learning rate of the regression")
    parser.add_argument("--dagger-replan-steps", type=int, default=4,
                        help="DAgger labels: at least this many steps between the planner's replans when the learner "
                             "leaves its plan (default 4; more is cheaper)")
    parser.add_argument("--demo-noise", type=float, default=0.0,
                        help="DART: Gaussian noise (std) added to the planner's executed actions in the "
                             "demonstrations (default 0)")
    parser.add_argument("--shield", action="store_true",
                        help="train the residual through the predictive safety shield (agents/policies/shield.py): the env "
                             "runs at residual_scale 2, the policy's action is read at --shield-inner-scale, and the "
                             "saved policy is always deployed under the shield")
    parser.add_argument("--stochastic", action="store_true",
                        help="deploy the policy as PPO trains it, sampling its Gaussian (seeded by the evaluation's "
                             "seed) instead of its mean action: config.json records deterministic=false, which "
                             "evaluation, the leaderboard and the periodic evaluation follow")
    parser.add_argument("--shield-inner-output", choices=("residual", "command"), default="residual",
                        help="with --shield: the policy's action is a residual on the controller's command "
                             "(default) or the normalized joint-velocity command itself (a direct policy)")
    parser.add_argument("--shield-inner-scale", type=float, default=0.5,
                        help="with --shield: the scale of the policy's residual action (default 0.5)")
    parser.add_argument("--eval-freq", type=int, default=DEFAULT_EVAL_FREQ,
                        help=f"evaluate every N env steps (0: never; default {DEFAULT_EVAL_FREQ})")
    parser.add_argument("--eval-episodes", type=int, default=DEFAULT_EVAL_EPISODES,
                        help=f"episodes per evaluation (default {DEFAULT_EVAL_EPISODES})")
    parser.add_argument("--eval-envs", type=int, default=None,
                        help="sub-envs of the eval env (default min(10, eval episodes)); fixes the eval episode set")
    parser.add_argument("--eval-env", action="append", default=[], metavar="NAME=VALUE",
                        help="evaluate on other episodes than the training ones: an env argument of the eval env "
                             "(YAML value), e.g. obstacle_speed_range=[0.05,0.2]; not one the policy depends on")
    parser.add_argument("--eval-seed", type=int, default=None,
                        help=f"seed of the eval env, re-applied at each evaluation (default seed+{EVAL_SEED_OFFSET})")
    parser.add_argument("--no-eval-at-start", dest="eval_at_start", action="store_false",
                        help="skip the evaluation before the first update")
    parser.add_argument("--checkpoint-freq", type=int, default=DEFAULT_CHECKPOINT_FREQ,
                        help=f"save a checkpoint every N env steps (0: never; default {DEFAULT_CHECKPOINT_FREQ})")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    parser.add_argument("--no-progress-bar", dest="progress_bar", action="store_false",
                        help="no tqdm/rich progress bar")
    parser.add_argument("--verbose", type=int, default=1, choices=(0, 1, 2), help="SB3 verbosity (default 1)")
    parser.add_argument("--plot", type=Path, default=None, metavar="RUN_DIR",
                        help="only draw RUN_DIR/learning_curve.png from its learning_curve.csv, then exit")
    return parser


def parse_eval_env(parser: argparse.ArgumentParser, items: Sequence[str]) -> dict[str, Any]:
    """``--eval-env NAME=VALUE`` items as env arguments; the policy's own arguments (observation and action
    layout) cannot differ between training and evaluation."""
    import yaml

    from agents.policies.registry import POLICY_ENV_KEYS

    changes: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            parser.error(f"--eval-env takes NAME=VALUE, got {item!r}")
        if name in POLICY_ENV_KEYS or name == "scenario":
            parser.error(f"--eval-env {name}: the eval env must keep the policy's {name} (choose another argument)")
        changes[name] = yaml.safe_load(value)
    return changes


def warm_start(parser: argparse.ArgumentParser, args: argparse.Namespace, model: Any, train_env: Any,
               env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``--imitate``: clone the teacher into ``model`` (see agents/training/imitation.py); the statistics for config.json."""
    from agents.policies.registry import resolve_policy
    from agents.training.imitation import imitate

    try:
        policy = resolve_policy(args.imitate, args.seed)
    except ValueError as error:
        parser.error(f"--imitate: {error}")
    defaults = {"link_features": False, "residual_gate": "none"}
    wrong = {k: v for k, v in policy.env_kwargs.items()
             if k != "controller" and env_kwargs.get(k, defaults.get(k)) != v}
    if wrong:
        parser.error(f"--imitate {args.imitate} needs env_kwargs {policy.env_kwargs}; set {wrong} with "
                     "--hp env_kwargs.NAME=VALUE")
    try:
        teacher = policy.build(train_env)
    except ValueError as error:
        parser.error(f"--imitate: {error}")
    started = time.time()
    collect_env = None
    if args.imitate_envs > 0:
        from agents.training.sb3 import make_vec_env

        collect_env = make_vec_env(env_kwargs, args.imitate_envs, args.seed + 20_000)
    stats = imitate(model, train_env, teacher, n_steps=args.imitate_steps, epochs=args.imitate_epochs,
                    batch_size=args.imitate_batch_size, seed=args.seed, collect_env=collect_env)
    if collect_env is not None:
        collect_env.close()
    stats.update(teacher=args.imitate, wall_time_s=round(time.time() - started, 1))
    print(f"warm start from {args.imitate}: {stats}", file=sys.stderr)
    return stats


def clone_planner(parser: argparse.ArgumentParser, args: argparse.Namespace, model: Any, train_env: Any,
                  env_kwargs: dict[str, Any], out: Path) -> dict[str, Any]:
    """``--imitate planner``: behaviour cloning on planner demonstrations collected across processes, then
    ``--dagger`` rounds (agents/training/imitation.py:clone_teacher); the statistics for config.json."""
    from agents.training.demonstrations import Demonstrations
    from agents.training.imitation import clone_teacher

    if args.env_id is None:
        parser.error("--imitate planner needs --env-id (the level whose episodes the planner demonstrates)")
    demos = None
    if args.demos is not None:
        try:
            demos = Demonstrations.load(args.demos)
        except (OSError, ValueError) as error:
            parser.error(f"--demos: {error}")
    try:
        stats = clone_teacher(model, train_env, args.env_id, env_kwargs, teacher=args.imitate,
                              episodes=args.demo_episodes, dagger_rounds=args.dagger,
                              dagger_episodes=args.dagger_episodes, seed=args.seed, workers=args.demo_workers,
                              n_envs=args.demo_envs, epochs=args.imitate_epochs, dagger_epochs=args.dagger_epochs,
                              batch_size=args.imitate_batch_size, learning_rate=args.imitate_lr,
                              teacher_fraction=args.teacher_fraction, min_replan_steps=args.dagger_replan_steps,
                              action_noise=args.demo_noise, save_dir=out / "imitation", demos=demos,
                              log=lambda message: print(message, file=sys.stderr))
    except ValueError as error:
        parser.error(f"--imitate {args.imitate}: {error}")
    return stats


def versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    result = {
        "python": platform.python_version(),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
    }
    try:
        result["redundant_avoid"] = metadata.version("redundant-avoid")
    except metadata.PackageNotFoundError:
        pass
    return result


def level_hyperparams_key(path: Path, env_id: str, action_mode: str) -> str | None:
    """The entry of a level: ``<env_id>-<action_mode>``, else ``<env_id>``, else ``None`` (the default one)."""
    import yaml

    with Path(path).open() as file:
        document = yaml.safe_load(file) or {}
    for key in (f"{env_id}-{action_mode}", env_id):
        if key in document:
            return key
    return None


def resume_config(resume: Path) -> dict[str, Any]:
    """The training record of the run a checkpoint belongs to (the mlp-v1 keys of its last policy dropped)."""
    config_path = RunFolder.find_config(resume)
    config = RunFolder(config_path.parent).read_config() if config_path is not None else {}
    return {k: v for k, v in config.items() if k not in MLP_KEYS}


def export_policy(run: RunFolder, folder: Path, model: Any, normalizer: Any, config: dict[str, Any]) -> None:
    """Write the policy of ``model`` (and its frozen normaliser) into ``folder`` as mlp-v1, under ``config``."""
    from agents.policies.model_files import save_mlp_policy, sb3_to_mlp

    env_kwargs = config["env_kwargs"]
    if config.get("env_id") not in (None, "RedundantAvoid-v0"):  # a level's own arguments come with its env id
        from agents.training.demonstrations import level_policy_env_kwargs

        env_kwargs = level_policy_env_kwargs(config["env_id"], env_kwargs)
    save_mlp_policy(folder, sb3_to_mlp(model, normalizer), env_kwargs, trained_by="sb3",
                    source=f"train_ppo run {run.path.name}", env_id=config["env_id"], extra_config=config)


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run the command line; returns the final ``config.json`` content (or ``{}`` for ``--plot``)."""
    parser = build_parser()
    args = parser.parse_args(argv)

    if args.plot is not None:
        from agents.training.sb3 import plot_learning_curve

        print(f"wrote {plot_learning_curve(args.plot)}")
        return {}
    if args.out is None:
        parser.error("--out is required to train")

    import torch

    torch.set_num_threads(max(1, args.torch_threads))

    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.logger import CSVOutputFormat
    from stable_baselines3.common.utils import configure_logger

    from agents.training.callbacks import EpisodeSafetyCallback, SafetyEvalCallback
    from agents.training.sb3 import (
        DEFAULT_HYPERPARAMS,
        ENV_ID,
        load_hyperparams,
        make_eval_env,
        make_train_env,
        plot_learning_curve,
        resolve_hyperparams,
    )

    started = time.time()
    previous: dict[str, Any] = {}
    if args.resume is not None:
        if not args.resume.is_file():
            parser.error(f"--resume: no model file at {args.resume}")
        previous = resume_config(args.resume)
        if previous.get("argv"):
            # The resumed run keeps the first run's overrides; those given now come later and win.
            first = parser.parse_args(list(previous["argv"][1:]))
            args.hp = [*first.hp, *args.hp]
            args.eval_env = args.eval_env or first.eval_env
            # What the model's spaces and deployment depend on comes from the first run unless given now
            # (resuming a level or shielded run without them built the wrong env).
            for name in RESUMED_SETTINGS:
                if getattr(args, name) == parser.get_default(name):
                    setattr(args, name, getattr(first, name))
    action_mode = args.action_mode or previous.get("action_mode")
    if action_mode is None:
        parser.error("--action-mode is required")
    if previous.get("action_mode") not in (None, action_mode):
        parser.error(f"--action-mode {action_mode} but {args.resume} was trained with {previous['action_mode']}")

    hyperparams_path = args.hyperparams or DEFAULT_HYPERPARAMS
    level = None
    if args.env_id is not None:
        from agents.evaluation.harness import level_of

        try:
            level = level_of(args.env_id)
        except ValueError as error:
            parser.error(f"--env-id: {error}")
    hyperparams_key = args.hyperparams_key or (level_hyperparams_key(hyperparams_path, args.env_id, action_mode)
                                               if level is not None else None)
    key, raw = load_hyperparams(hyperparams_path, hyperparams_key, action_mode, args.hp)
    hp = resolve_hyperparams(raw)
    n_envs = args.n_envs if args.n_envs is not None else hp["n_envs"]
    total_timesteps = int(args.total_timesteps) if args.total_timesteps is not None else hp["n_timesteps"]
    if total_timesteps is None or total_timesteps <= 0:
        parser.error("--total-timesteps must be > 0 (or set n_timesteps in the hyperparameter entry)")
    if n_envs < 1:
        parser.error("--n-envs must be >= 1")
    env_kwargs = dict(hp["env_kwargs"])
    for name, value in (("action_mode", action_mode), ("scenario", args.scenario)):
        if name in env_kwargs and env_kwargs[name] != value and not (name == "scenario" and args.env_id):
            parser.error(f"env_kwargs.{name}={env_kwargs[name]!r} conflicts with --{name.replace('_', '-')} {value}")
    env_kwargs = {"action_mode": action_mode, "scenario": args.scenario, **env_kwargs}
    if args.env_id is not None:
        env_kwargs.update(level.kwargs)
    shield = None
    if args.shield:
        from agents.policies.shield import ENV_KWARGS as SHIELD_ENV_KWARGS
        from agents.policies.shield import ShieldConfig

        if action_mode != "residual":
            parser.error("--shield goes with --action-mode residual")
        try:
            shield = ShieldConfig(inner_residual_scale=args.shield_inner_scale, inner_output=args.shield_inner_output)
        except ValueError as error:
            parser.error(f"--shield-inner-scale / --shield-inner-output: {error}")
        env_kwargs.update(SHIELD_ENV_KWARGS)
    normalize = hp["normalize"]
    eval_env_kwargs = {**env_kwargs, **parse_eval_env(parser, args.eval_env)}
    eval_seed = args.eval_seed if args.eval_seed is not None else args.seed + EVAL_SEED_OFFSET
    eval_envs = args.eval_envs if args.eval_envs is not None else max(1, min(10, args.eval_episodes))

    out: Path = args.out
    run = RunFolder(out)
    if args.resume is None and run.holds_run() and not args.overwrite:
        parser.error(f"{out} already holds a run ({run.CONFIG}); pass --resume CHECKPOINT, --overwrite or "
                     "another --out")
    out.mkdir(parents=True, exist_ok=True)
    checkpoints, best = run.checkpoints, run.best

    # -- envs and model ------------------------------------------------------------------------------------
    stats_path = None
    if args.resume is not None:
        stats_path = RunFolder.find_vecnormalize(args.resume)
        if normalize is not None and stats_path is None:
            parser.error(f"--resume: {args.resume} was trained with VecNormalize but its statistics are missing "
                         f"(expected a matching *_vecnormalize_*_steps.pkl or {run.VECNORMALIZE} next to it)")
    imitation: dict[str, Any] | None = None
    if args.imitate is not None and args.resume is not None:
        parser.error("--imitate warm-starts a new run; a resumed one already has its policy")
    # A resumed run draws other episodes than the first segment did (the seed moves on with the timesteps).
    ppo_kwargs = dict(hp["ppo_kwargs"])
    if args.resume is None:
        train_seed = args.seed
        train_env = make_train_env(env_kwargs, n_envs, train_seed, normalize, shield=shield)
        model = PPO(hp["policy"], train_env, seed=args.seed, device="cpu", verbose=args.verbose, **ppo_kwargs)
        if args.imitate == "planner" or args.dagger > 0 or args.demos is not None:
            if args.imitate != "planner":
                parser.error("--dagger and --demos go with --imitate planner")
            imitation = clone_planner(parser, args, model, train_env, env_kwargs, out)
        elif args.imitate is not None:
            imitation = warm_start(parser, args, model, train_env, env_kwargs)
    else:
        train_env = make_train_env(env_kwargs, n_envs, None, normalize, normalize_stats=stats_path, shield=shield)
        load_kwargs = {k: v for k, v in ppo_kwargs.items() if k != "policy_kwargs"}
        model = PPO.load(str(args.resume), env=train_env, device="cpu", verbose=args.verbose, **load_kwargs)
        # Seeds torch/numpy/random, the action space and (at the reset learn() does) the training env.
        train_seed = args.seed + int(model.num_timesteps)
        model.set_random_seed(train_seed)
        wanted = ppo_kwargs.get("policy_kwargs", {})
        if wanted != model.policy_kwargs:
            print(f"warning: --resume keeps the model's policy_kwargs {model.policy_kwargs}, not {wanted}",
                  file=sys.stderr)
    eval_env = make_eval_env(eval_env_kwargs, eval_envs, eval_seed, normalize, shield=shield)
    start_timesteps = int(model.num_timesteps)
    remaining = total_timesteps - start_timesteps
    if remaining <= 0:
        parser.error(f"the model already has {start_timesteps} timesteps >= --total-timesteps {total_timesteps}")

    logger = configure_logger(args.verbose, str(out / "tb"), TB_LOG_NAME, reset_num_timesteps=args.resume is None)
    csv_name = "progress.csv" if args.resume is None else f"progress_from_{start_timesteps}.csv"
    logger.output_formats.append(CSVOutputFormat(str(out / csv_name)))
    model.set_logger(logger)

    # -- config.json ---------------------------------------------------------------------------------------
    segment = {
        "command": shlex.join([sys.executable, *sys.argv]) if argv is None else shlex.join(["train_ppo.py", *argv]),
        "resumed_from": str(args.resume) if args.resume is not None else None,
        "start_timesteps": start_timesteps,
        "train_seed": train_seed,
        "started_at": datetime.fromtimestamp(started, timezone.utc).isoformat(timespec="seconds"),
    }
    earlier = previous.get("segments", []) if args.resume is not None else []
    earlier = [s for s in earlier if s.get("end_timesteps", 0) <= start_timesteps]
    config: dict[str, Any] = {
        "algo": "PPO",
        "env_id": args.env_id or ENV_ID,
        "status": "running",
        "command": segment["command"],
        "argv": list(sys.argv if argv is None else ["train_ppo.py", *argv]),
        "cwd": str(Path.cwd()),
        "action_mode": action_mode,
        "scenario": args.scenario,
        "env_kwargs": env_kwargs,
        "normalize": normalize,
        "shield": shield.to_dict() if shield is not None else None,
        "deterministic": not args.stochastic,
        "seed": args.seed,
        "eval_seed": eval_seed,
        "n_envs": n_envs,
        "eval": {"freq": args.eval_freq, "episodes": args.eval_episodes, "n_envs": eval_envs,
                 "env_kwargs": eval_env_kwargs,
                 "deterministic": not args.stochastic, "at_start": args.eval_at_start},
        "checkpoint_freq": args.checkpoint_freq,
        "torch_threads": max(1, args.torch_threads),
        "hyperparams_file": str(hyperparams_path),
        "hyperparams_key": key,
        "hyperparams": {**raw, "n_envs": n_envs, "n_timesteps": total_timesteps},
        "ppo_kwargs": {k: (v if isinstance(v, (int, float, str, bool, dict, list, type(None))) else repr(v))
                       for k, v in ppo_kwargs.items()},
        "policy": hp["policy"],
        "requested_total_timesteps": total_timesteps,
        "total_timesteps": start_timesteps,
        "wall_time_s": 0.0,
        "versions": versions(),
        "segments": [*earlier, segment],
    }
    if imitation is not None:
        config["imitation"] = imitation
    elif previous.get("imitation") is not None:
        config["imitation"] = previous["imitation"]
    if args.resume is not None:
        config["resumed_from"] = str(args.resume)
        config["wall_time_s"] = float(sum(s.get("wall_time_s", 0.0) for s in earlier))
    config_path = run.write_config(config)

    # -- callbacks -----------------------------------------------------------------------------------------
    callbacks: list[Any] = [EpisodeSafetyCallback()]
    eval_callback = None
    if args.eval_freq > 0:
        eval_callback = SafetyEvalCallback(
            eval_env,
            n_eval_episodes=args.eval_episodes,
            eval_freq=max(args.eval_freq // n_envs, 1),
            log_path=str(out),
            best_model_save_path=str(best),
            deterministic=not args.stochastic,
            verbose=args.verbose,
            eval_seed=eval_seed,
            learning_curve_path=out / "learning_curve.csv",
            eval_at_start=args.eval_at_start,
            resume=args.resume is not None,
            config_path=config_path,
        )
        callbacks.append(eval_callback)
    if args.checkpoint_freq > 0:
        callbacks.append(CheckpointCallback(max(args.checkpoint_freq // n_envs, 1), str(checkpoints),
                                            save_vecnormalize=True, verbose=min(args.verbose, 1)))

    # -- train ---------------------------------------------------------------------------------------------
    status = "finished"
    learn_started = time.time()
    try:
        model.learn(total_timesteps=remaining, callback=CallbackList(callbacks), tb_log_name=TB_LOG_NAME,
                    reset_num_timesteps=args.resume is None, progress_bar=args.progress_bar)
    except KeyboardInterrupt:
        status = "interrupted"
        print("interrupted: saving the model as it is", file=sys.stderr)
    learn_time = time.time() - learn_started

    model.save(run.model_path)
    normalizer = model.get_vec_normalize_env()
    if normalizer is not None:
        normalizer.save(str(run.vecnormalize_path))
    segment.update(end_timesteps=int(model.num_timesteps), wall_time_s=round(time.time() - started, 2),
                   learn_time_s=round(learn_time, 2),
                   fps=round((model.num_timesteps - start_timesteps) / max(learn_time, 1e-9), 1))
    config.update(status=status, total_timesteps=int(model.num_timesteps),
                  wall_time_s=round(float(sum(s.get("wall_time_s", 0.0) for s in config["segments"])), 2),
                  finished_at=datetime.now(timezone.utc).isoformat(timespec="seconds"))
    if eval_callback is not None and eval_callback.last_metrics:
        config["last_eval"] = eval_callback.last_metrics
        config["best_mean_reward"] = eval_callback.best_mean_reward
    # The policies, pickle-free: the run folder and best/ are mlp-v1 policy folders (agents.policies.model_files).
    export_policy(run, run.path, model, normalizer, config)
    if run.best_model_path.is_file():
        from agents.training.sb3 import load_policy

        # best/ was written by this process's EvalCallback a moment ago: our own file, safe to unpickle.
        best_model, best_normalizer, _ = load_policy(run.best_model_path, trust_pickle=True)
        export_policy(run, run.best, best_model, best_normalizer, config)
    if run.learning_curve_path.is_file():
        try:
            plot_learning_curve(out)
        except (ImportError, ValueError) as error:
            print(f"no learning_curve.png: {error}", file=sys.stderr)
    train_env.close()
    eval_env.close()
    print(f"{status}: {model.num_timesteps} timesteps in {learn_time:.0f} s "
          f"({segment['fps']:.0f} steps/s incl. evaluations); policy in {out} (pickle-free: evaluate --policy {out})")
    return config
