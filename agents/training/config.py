"""The settings of a training run (PPO, SAC or TQC), written once: :class:`TrainConfig` (a frozen dataclass, one
``help`` per field), from which the ``redundant-avoid train`` parser is generated (:func:`build_parser`).

``train(TrainConfig(...))`` (:func:`agents.training.train.train`) is the library call; the command line parses its
options into a config (:func:`config_from_args`) and calls it. A resumed run is the first run's config with the
options given again (:meth:`TrainConfig.from_run`). ``config.json`` keeps the config (``"train_config"``); run
folders written before that entry are read back from their recorded command line.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.policies.env_wrappers import check_env_wrapper
from agents.policies.run_folder import RunFolder
from redundant_avoid_env.scenarios import SCENARIO_NAMES
from redundant_avoid_env.task import ACTION_MODES

__all__ = ["DEFAULT_CHECKPOINT_FREQ", "DEFAULT_EVAL_EPISODES", "DEFAULT_EVAL_FREQ", "EVAL_SEED_OFFSET",
           "TrainConfig", "build_parser", "config_from_args", "option_names"]

DEFAULT_EVAL_FREQ = 50_000
DEFAULT_CHECKPOINT_FREQ = 200_000
DEFAULT_EVAL_EPISODES = 100
EVAL_SEED_OFFSET = 1000
#: A resumed run continues its policy: it does not warm-start again.
WARM_START_FIELDS = ("imitate", "dagger", "demos")
PATH_FIELDS = ("hyperparams", "out", "resume", "demos")


def _opt(help: str, **argparse_kwargs: Any) -> dict[str, Any]:
    """A field's metadata: its help text and the ``add_argument`` keywords of its option."""
    return {"help": help, "argparse": argparse_kwargs}


@dataclass(frozen=True)
class TrainConfig:
    """One PPO, SAC or TQC run on ``RedundantAvoid-v0`` or a level; each field is the ``redundant-avoid train``
    option of the same name (``--total-timesteps`` for ``total_timesteps``), its ``help`` the option's."""

    algo: str = field(default="ppo", metadata=_opt(
        "SB3 algorithm: ppo, sac or tqc (sb3-contrib) (hyperparameters from agents/hyperparams/<algo>.yml, as in "
        "rl-baselines3-zoo)",
        choices=("ppo", "sac", "tqc")))
    action_mode: str | None = field(default=None, metadata=_opt(
        "env action mode (required, except with --plot or when --resume finds a config.json)", choices=ACTION_MODES))
    total_timesteps: int | None = field(default=None, metadata=_opt(
        "total env steps of the run (default: n_timesteps of the hyperparameter entry)", type=float))
    n_envs: int | None = field(default=None, metadata=_opt("parallel sub-envs (default: n_envs of the entry)",
                                                           type=int))
    seed: int = field(default=0, metadata=_opt("seed of the algorithm and of the training env (sub-env i: seed+i)",
                                               type=int))
    scenario: str = field(default="random", metadata=_opt("env scenario (default random)", choices=SCENARIO_NAMES))
    env_id: str | None = field(default=None, metadata=_opt(
        "train on a registered level (RedundantAvoidLevel1-v0, RedundantAvoidLevel2-v0) or training variant "
        "(RedundantAvoidPenalized-v0: level 0 under the direct learners' reward): its env arguments win over "
        "--scenario and env_kwargs; hyperparameter entry LEVEL-<action-mode>, else LEVEL. A variant's policy is "
        "recorded as acting in its level (config.json env_id; training_env_id: the variant)", metavar="LEVEL"))
    hyperparams: Path | None = field(default=None, metadata=_opt("YAML file (default hyperparams/ppo.yml)",
                                                                 type=Path))
    hyperparams_key: str | None = field(default=None, metadata=_opt(
        "entry of the YAML file (default RedundantAvoid-v0-<action-mode>)"))
    hp: tuple[str, ...] = field(default=(), metadata=_opt(
        "override a hyperparameter (YAML value; env_kwargs.NAME=VALUE for env arguments)", action="append",
        metavar="KEY=VALUE"))
    out: Path | None = field(default=None, metadata=_opt("run folder, e.g. runs/NAME (required to train)", type=Path))
    overwrite: bool = field(default=False, metadata=_opt(
        "allow training into an --out that already holds a run (without --resume)"))
    resume: Path | None = field(default=None, metadata=_opt(
        "continue training this model (a checkpoint or model.zip), with its VecNormalize stats and the first run's "
        "settings (given ones override them; --hp adds to the first run's). These are SB3 pickles, unpickled here: "
        "resume only runs you made", type=Path, metavar="MODEL.zip"))
    refill_buffer: int = field(default=0, metadata=_opt(
        "with --resume of a SAC or TQC run: first collect N env steps with the resumed policy (sampled, as it "
        "trains; no gradient step) into its replay buffer, which SB3 keeps out of model.zip (default 0: the "
        "resumed run learns from an empty buffer). The N steps count in the run's timesteps", type=int,
        metavar="N"))
    save_replay_buffer: bool = field(default=False, metadata=_opt(
        "SAC/TQC: the latest checkpoints (--replay-buffers-kept) and the final model.zip keep the replay buffer "
        "too (SB3's pickle, <prefix>_replay_buffer_<N>_steps.pkl / replay_buffer.pkl; its whole capacity, ~0.3 GB "
        "for 1 M transitions of the level-0 observation), which --resume then loads: the resumed run learns from "
        "the buffer it had"))
    replay_buffers_kept: int = field(default=1, metadata=_opt(
        "with --save-replay-buffer: how many of the latest checkpoints keep their buffer (default 1; 0: every "
        "one, as SB3 does). Older buffers are deleted as newer ones are saved, so that a long run does not fill the "
        "disk; an older checkpoint then resumes with an empty buffer", type=int, metavar="N"))
    imitate: str | None = field(default=None, metadata=_opt(
        "warm start: clone this teacher policy (any policy of agents.policies.registry, e.g. look_ahead_filter, or a "
        "policy folder) into the actor and value before PPO fine-tunes it (agents/training/imitation.py); the "
        "training env must have the teacher's env arguments (look_ahead_filter: env_kwargs link_features=true and "
        "residual_gate=look_ahead)", metavar="POLICY"))
    imitate_steps: int = field(default=200_000, metadata=_opt("env steps of teacher rollouts for --imitate", type=int))
    imitate_epochs: int = field(default=100, metadata=_opt("regression epochs for --imitate", type=int))
    imitate_batch_size: int = field(default=256, metadata=_opt("regression minibatch for --imitate", type=int))
    imitate_envs: int = field(default=0, metadata=_opt(
        "run the teacher in an env of this many sub-envs (faster for many steps; 0: the training env)", type=int))
    dagger: int = field(default=0, metadata=_opt(
        "with --imitate planner: N DAgger rounds after behaviour cloning (the clone acts, the planner labels the "
        "states it visits; agents/training/imitation.py:clone_teacher)", type=int, metavar="N"))
    demo_episodes: int = field(default=200, metadata=_opt(
        "with --imitate planner: episodes of planner demonstrations (default 200)", type=int))
    dagger_episodes: int = field(default=100, metadata=_opt("episodes per DAgger round (default 100)", type=int))
    dagger_epochs: int | None = field(default=None, metadata=_opt(
        "regression epochs after each DAgger round (default --imitate-epochs)", type=int))
    demo_workers: int = field(default=2, metadata=_opt("processes collecting demonstrations", type=int))
    demo_envs: int = field(default=16, metadata=_opt("sub-envs per collecting process", type=int))
    demos: Path | None = field(default=None, metadata=_opt(
        "with --imitate planner: start from these recorded demonstrations (agents.training.demonstrations) instead "
        "of collecting them", type=Path, metavar="FILE.npz"))
    teacher_fraction: float = field(default=0.0, metadata=_opt(
        "DAgger's beta: share of DAgger episodes the planner acts in (default 0)", type=float))
    imitate_lr: float = field(default=1e-3, metadata=_opt("Adam learning rate of the regression", type=float))
    dagger_replan_steps: int = field(default=4, metadata=_opt(
        "DAgger labels: at least this many steps between the planner's replans when the learner leaves its plan "
        "(default 4; more is cheaper)", type=int))
    demo_noise: float = field(default=0.0, metadata=_opt(
        "DART: Gaussian noise (std) added to the planner's executed actions in the demonstrations (default 0)",
        type=float))
    stochastic: bool = field(default=False, metadata=_opt(
        "deploy the policy as PPO trains it, sampling its Gaussian (seeded by the evaluation's seed) instead of its "
        "mean action: config.json records deterministic=false, which evaluation, the leaderboard and the periodic "
        "evaluation follow"))
    env_wrapper: Mapping[str, Mapping[str, Any]] | None = field(default=None, metadata={
        "help": "wrappers the policy trains and is deployed under, {name: settings} (agents.policies.env_wrappers; "
                "on the command line: --shield and its options)"})
    eval_freq: int = field(default=DEFAULT_EVAL_FREQ, metadata=_opt(
        f"evaluate every N env steps (0: never; default {DEFAULT_EVAL_FREQ})", type=int))
    eval_episodes: int = field(default=DEFAULT_EVAL_EPISODES, metadata=_opt(
        f"episodes per evaluation (default {DEFAULT_EVAL_EPISODES})", type=int))
    eval_envs: int | None = field(default=None, metadata=_opt(
        "sub-envs of the eval env (default min(10, eval episodes)); fixes the eval episode set", type=int))
    eval_env: tuple[str, ...] = field(default=(), metadata=_opt(
        "evaluate on other episodes than the training ones: an env argument of the eval env (YAML value), e.g. "
        "obstacle_speed_range=[0.05,0.2]; not one the policy depends on", action="append", metavar="NAME=VALUE"))
    eval_seed: int | None = field(default=None, metadata=_opt(
        f"seed of the eval env, re-applied at each evaluation (default seed+{EVAL_SEED_OFFSET})", type=int))
    eval_at_start: bool = field(default=True, metadata=_opt("skip the evaluation before the first update",
                                                            flag="--no-eval-at-start"))
    checkpoint_freq: int = field(default=DEFAULT_CHECKPOINT_FREQ, metadata=_opt(
        f"save a checkpoint every N env steps (0: never; default {DEFAULT_CHECKPOINT_FREQ})", type=int))
    torch_threads: int = field(default=1, metadata=_opt("torch.set_num_threads (default 1)", type=int))
    progress_bar: bool = field(default=True, metadata=_opt("no tqdm/rich progress bar", flag="--no-progress-bar"))
    verbose: int = field(default=1, metadata=_opt("SB3 verbosity (default 1)", type=int, choices=(0, 1, 2)))

    def __post_init__(self) -> None:
        # Plain, JSON-able values whatever came in (lists from JSON, strings from the command line).
        for name in ("hp", "eval_env"):
            object.__setattr__(self, name, tuple(str(item) for item in getattr(self, name)))
        for name in PATH_FIELDS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, Path(value))
        if self.total_timesteps is not None:
            object.__setattr__(self, "total_timesteps", int(self.total_timesteps))
        object.__setattr__(self, "env_wrapper", check_env_wrapper(self.env_wrapper))

    def replace(self, **changes: Any) -> TrainConfig:
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise ValueError(f"unknown TrainConfig fields {unknown}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: paths as strings, tuples as lists."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = str(value) if isinstance(value, Path) else list(value) if isinstance(value, tuple) else value
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TrainConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown TrainConfig fields {unknown}; known: {sorted(known)}")
        return cls(**dict(values))

    @classmethod
    def from_run(cls, checkpoint: str | Path, **overrides: Any) -> TrainConfig:
        """The config that continues the run ``checkpoint`` (a checkpoint or ``model.zip``) belongs to: its first
        config with ``resume=checkpoint``, no warm start, and ``overrides`` on top (``hp`` items are added after the
        first run's, so they win)."""
        checkpoint = Path(checkpoint)
        config_path = RunFolder.find_config(checkpoint)
        record = RunFolder(config_path.parent).read_config() if config_path is not None else {}
        if record.get("train_config") is not None:
            first = cls.from_dict(record["train_config"])
        elif record.get("argv"):  # written before "train_config": read back from its command line
            first = config_from_args(build_parser().parse_args(list(record["argv"][1:])))
        else:
            first = cls()
        if first.action_mode is None:
            first = first.replace(action_mode=record.get("action_mode"))
        resumed = first.replace(resume=checkpoint, overwrite=False,
                                **{name: cls.__dataclass_fields__[name].default for name in WARM_START_FIELDS})
        overrides = dict(overrides)
        overrides["hp"] = (*resumed.hp, *overrides.get("hp", ()))
        return resumed.replace(**overrides)


def option_names() -> list[str]:
    """The ``--options`` of the generated parser, one per field that has one."""
    return [f.metadata["argparse"].get("flag", "--" + f.name.replace("_", "-"))
            for f in dataclasses.fields(TrainConfig) if "argparse" in f.metadata]


def build_parser(description: str | None = None) -> argparse.ArgumentParser:
    """The ``redundant-avoid train`` parser: one option per :class:`TrainConfig` field, plus ``--shield`` (the
    ``shield`` entry of ``env_wrapper``) and ``--plot``."""
    parser = argparse.ArgumentParser(
        description=description or "Train PPO, SAC or TQC (Stable-Baselines3, sb3-contrib) on RedundantAvoid-v0.",
        formatter_class=argparse.RawDescriptionHelpFormatter, prog="redundant-avoid train",
        epilog="See the docstring of agents.training.train for examples and the run folder it writes; the options are "
               "the fields of agents.training.config.TrainConfig.")
    for f in dataclasses.fields(TrainConfig):
        if "argparse" not in f.metadata:
            continue
        kwargs = dict(f.metadata["argparse"])
        flag = kwargs.pop("flag", "--" + f.name.replace("_", "-"))
        if f.type == "bool":
            kwargs["action"] = "store_false" if f.default else "store_true"
        default = list(f.default) if kwargs.get("action") == "append" else f.default
        parser.add_argument(flag, dest=f.name, default=default, help=f.metadata["help"], **kwargs)
    parser.add_argument("--shield", action="store_true",
                        help="train the residual through the predictive safety shield (agents/policies/shield.py): "
                             "the env runs at residual_scale 2, the policy's action is read at --shield-inner-scale, "
                             "and the saved policy is always deployed under the shield (env_wrapper shield)")
    parser.add_argument("--shield-inner-output", choices=("residual", "command"), default="residual",
                        help="with --shield: the policy's action is a residual on the controller's command "
                             "(default) or the normalized joint-velocity command itself (a direct policy)")
    parser.add_argument("--shield-inner-scale", type=float, default=0.5,
                        help="with --shield: the scale of the policy's residual action (default 0.5)")
    parser.add_argument("--plot", type=Path, default=None, metavar="RUN_DIR",
                        help="only draw RUN_DIR/learning_curve.png from its learning_curve.csv, then exit")
    return parser


def config_from_args(args: argparse.Namespace, only_given: Sequence[str] | None = None) -> TrainConfig:
    """The config of parsed options (``--shield`` and its options as the ``shield`` env wrapper)."""
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig) if hasattr(args, f.name)}
    if getattr(args, "shield", False):
        values["env_wrapper"] = {"shield": {"inner_residual_scale": args.shield_inner_scale,
                                            "inner_output": args.shield_inner_output}}
    return TrainConfig(**values)


def given_options(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, Any]:
    """The config fields whose options differ from their defaults (what a resumed run overrides)."""
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)
             if hasattr(args, f.name) and getattr(args, f.name) != parser.get_default(f.name)}
    if getattr(args, "shield", False):
        given["env_wrapper"] = config_from_args(args).env_wrapper
    return given
