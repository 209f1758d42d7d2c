"""Train PPO, SAC or TQC (Stable-Baselines3, sb3-contrib) on ``RedundantAvoid-v0`` or a level, in any action mode.

Examples::

    redundant-avoid train --action-mode residual --total-timesteps 2000000 --seed 0 --out runs/ppo_residual
    redundant-avoid train --action-mode joint_velocity --n-envs 16 --hp n_steps=512 --hp ent_coef=0.001 \\
        --hp env_kwargs.n_obstacles=3 --out runs/ppo_jv_k3
    # continue a run from a checkpoint, up to 4M steps in total (same --out, same hyperparameters):
    redundant-avoid train --action-mode residual --total-timesteps 4000000 --out runs/ppo_residual \\
        --resume runs/ppo_residual/checkpoints/rl_model_2000000_steps.zip
    # draw runs/ppo_residual/learning_curve.png from its learning_curve.csv:
    redundant-avoid train --plot runs/ppo_residual

``--algo sac`` trains SAC instead (its entries in ``hyperparams/sac.yml``), ``--algo tqc`` sb3-contrib's TQC
(``hyperparams/tqc.yml``); a resumed SAC or TQC run starts with an empty replay buffer, SB3 does not keep it in
``model.zip`` (``--refill-buffer N`` first collects N steps of the resumed policy into it, without updates), unless
the run kept it (``--save-replay-buffer``: beside every checkpoint and ``model.zip``; ``--resume`` loads it).
Hyperparameters come from ``hyperparams/<algo>.yml`` (rl-baselines3-zoo format, entry ``RedundantAvoid-v0-<mode>``),
``--hp KEY=VALUE`` overrides them; ``--n-envs`` and ``--total-timesteps`` override ``n_envs``/``n_timesteps``.
``--total-timesteps`` is the run's total: a resumed run trains the difference (at least one full rollout; PPO
always finishes its rollout, so the final count is rounded up to a multiple of ``n_envs * n_steps``).

The library call is :func:`train` on a :class:`agents.training.config.TrainConfig` (its fields are the options);
:func:`main` is the command line. Writes the run folder of :class:`agents.policies.run_folder.RunFolder` into
``--out``: ``config.json`` (command line, the ``train_config``, resolved hyperparameters, ``action_mode``,
``env_kwargs``, seeds, versions, wall time, timesteps and, at the end, the
``redundant-avoid/mlp-v1`` keys) with ``weights.safetensors`` — the final policy, pickle-free: ``--out`` is a
policy folder for ``evaluate --policy`` —, ``best/`` (the best model by eval mean reward, likewise pickle-free),
SB3's own ``model.zip`` / ``vecnormalize.pkl`` and ``checkpoints/`` (pickles: they exist to ``--resume``, which
unpickles them — resume only runs you made), ``learning_curve.csv`` / ``.png``, ``evaluations.npz``,
``progress.csv`` and TensorBoard logs in ``tb/``.
"""

from __future__ import annotations

import os
import platform
import shlex
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies.env_wrappers import wrapper_env_kwargs
from agents.policies.model_files import MLP_FORMAT_KEYS
from agents.policies.run_folder import RunFolder
from agents.training.config import EVAL_SEED_OFFSET, TrainConfig, build_parser, config_from_args, given_options
from redundant_avoid_env import ENV_ID
from redundant_avoid_env.validation import integer_in_range

__all__ = ["TrainConfig", "build_parser", "main", "train", "train_run"]

#: Keys of config.json that describe the exported policy, not the training run.
MLP_KEYS = MLP_FORMAT_KEYS
#: The shipped hyperparameter file as a config.json records it (relative to the checkout, no machine path).
DEFAULT_HYPERPARAMS_NAME = "agents/hyperparams/ppo.yml"


@dataclass(frozen=True)
class Setup:
    """What a config resolves to: the hyperparameter entry, the env arguments and the evaluation."""

    action_mode: str
    hyperparams_path: Path
    key: str
    raw: dict[str, Any]
    hp: dict[str, Any]
    n_envs: int
    total_timesteps: int
    env_kwargs: dict[str, Any]
    eval_env_kwargs: dict[str, Any]
    eval_seed: int
    eval_envs: int


def parse_eval_env(items: Sequence[str]) -> dict[str, Any]:
    """``--eval-env NAME=VALUE`` items as env arguments; the policy's own arguments (observation and action
    layout) cannot differ between training and evaluation."""
    import yaml

    from agents.policies.registry import POLICY_ENV_KEYS

    changes: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--eval-env takes NAME=VALUE, got {item!r}")
        if name in POLICY_ENV_KEYS or name == "scenario":
            raise ValueError(f"--eval-env {name}: the eval env must keep the policy's {name} (choose another argument)")
        changes[name] = yaml.safe_load(value)
    return changes


def resolve_setup(config: TrainConfig, previous: dict[str, Any]) -> Setup:
    """The hyperparameters, env arguments and evaluation of ``config`` (``previous``: the resumed run's record)."""
    from agents.training.sb3 import default_hyperparams, load_hyperparams, resolve_hyperparams

    action_mode = config.action_mode or previous.get("action_mode")
    if action_mode is None:
        raise ValueError("--action-mode is required")
    if previous.get("action_mode") not in (None, action_mode):
        raise ValueError(f"--action-mode {action_mode} but {config.resume} was trained with "
                         f"{previous['action_mode']}")
    if str(previous.get("algo", config.algo)).lower() != config.algo:
        raise ValueError(f"--algo {config.algo} but {config.resume} was trained with {previous['algo']}")
    hyperparams_path = config.hyperparams or default_hyperparams(config.algo)
    level = training_level(config.env_id) if config.env_id is not None else None
    hyperparams_key = config.hyperparams_key or (
        level_hyperparams_key(hyperparams_path, config.env_id, action_mode) if level is not None else None)
    key, raw = load_hyperparams(hyperparams_path, hyperparams_key, action_mode, config.hp)
    hp = resolve_hyperparams(raw, config.algo)
    n_envs = config.n_envs if config.n_envs is not None else hp["n_envs"]
    total_timesteps = config.total_timesteps if config.total_timesteps is not None else hp["n_timesteps"]
    if total_timesteps is None or total_timesteps <= 0:
        raise ValueError("--total-timesteps must be > 0 (or set n_timesteps in the hyperparameter entry)")
    if n_envs < 1:
        raise ValueError("--n-envs must be >= 1")
    env_kwargs = dict(hp["env_kwargs"])
    for name, value in (("action_mode", action_mode), ("scenario", config.scenario)):
        if name in env_kwargs and env_kwargs[name] != value and not (name == "scenario" and config.env_id):
            raise ValueError(f"env_kwargs.{name}={env_kwargs[name]!r} conflicts with --{name.replace('_', '-')} "
                             f"{value}")
    env_kwargs = {"action_mode": action_mode, "scenario": config.scenario, **env_kwargs}
    if level is not None:
        env_kwargs.update(level.kwargs)
    env_kwargs.update(wrapper_env_kwargs(config.env_wrapper, action_mode))
    eval_env_kwargs = {**env_kwargs, **parse_eval_env(config.eval_env)}
    eval_seed = config.eval_seed if config.eval_seed is not None else config.seed + EVAL_SEED_OFFSET
    eval_envs = config.eval_envs if config.eval_envs is not None else max(1, min(10, config.eval_episodes))
    return Setup(action_mode, Path(hyperparams_path), key, raw, hp, int(n_envs), int(total_timesteps), env_kwargs,
                 eval_env_kwargs, eval_seed, eval_envs)


def warm_start(config: TrainConfig, model: Any, train_env: Any, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``--imitate``: clone the teacher into ``model`` (see agents/training/imitation.py); the statistics for
    config.json."""
    from agents.policies.registry import resolve_policy
    from agents.training.imitation import imitate

    try:
        policy = resolve_policy(config.imitate, config.seed)
    except ValueError as error:
        raise ValueError(f"--imitate: {error}") from error
    defaults = {"link_features": False, "residual_gate": "none"}
    wrong = {k: v for k, v in policy.env_kwargs.items()
             if k != "controller" and env_kwargs.get(k, defaults.get(k)) != v}
    if wrong:
        raise ValueError(f"--imitate {config.imitate} needs env_kwargs {policy.env_kwargs}; set {wrong} with "
                     "--hp env_kwargs.NAME=VALUE")
    try:
        teacher = policy.build(train_env)
    except ValueError as error:
        raise ValueError(f"--imitate: {error}") from error
    started = time.time()
    collect_env = None
    if config.imitate_envs > 0:
        from agents.training.sb3 import make_vec_env

        collect_env = make_vec_env(env_kwargs, config.imitate_envs, config.seed + 20_000)
    stats = imitate(model, train_env, teacher, n_steps=config.imitate_steps, epochs=config.imitate_epochs,
                    batch_size=config.imitate_batch_size, seed=config.seed, collect_env=collect_env)
    if collect_env is not None:
        collect_env.close()
    stats.update(teacher=config.imitate, wall_time_s=round(time.time() - started, 1))
    print(f"warm start from {config.imitate}: {stats}", file=sys.stderr)
    return stats


def clone_planner(config: TrainConfig, model: Any, train_env: Any, env_kwargs: dict[str, Any],
                  out: Path) -> dict[str, Any]:
    """``--imitate planner``: behaviour cloning on planner demonstrations collected across processes, then
    ``--dagger`` rounds (agents/training/imitation.py:clone_teacher); the statistics for config.json."""
    from agents.training.demonstrations import Demonstrations
    from agents.training.imitation import clone_teacher

    if config.env_id is None:
        raise ValueError("--imitate planner needs --env-id (the level whose episodes the planner demonstrates)")
    demos = None
    if config.demos is not None:
        try:
            demos = Demonstrations.load(config.demos)
        except (OSError, ValueError) as error:
            raise ValueError(f"--demos: {error}") from error
    try:
        stats = clone_teacher(model, train_env, evaluation_env_id(config.env_id), env_kwargs, teacher=config.imitate,
                              episodes=config.demo_episodes, dagger_rounds=config.dagger,
                              dagger_episodes=config.dagger_episodes, seed=config.seed, workers=config.demo_workers,
                              n_envs=config.demo_envs, epochs=config.imitate_epochs, dagger_epochs=config.dagger_epochs,
                              batch_size=config.imitate_batch_size, learning_rate=config.imitate_lr,
                              teacher_fraction=config.teacher_fraction, min_replan_steps=config.dagger_replan_steps,
                              action_noise=config.demo_noise, save_dir=out / "imitation", demos=demos,
                              log=lambda message: print(message, file=sys.stderr))
    except ValueError as error:
        raise ValueError(f"--imitate {config.imitate}: {error}") from error
    return stats


def versions() -> dict[str, str]:
    import gymnasium
    import sb3_contrib
    import stable_baselines3
    import torch

    result = {
        "python": platform.python_version(),
        "stable_baselines3": stable_baselines3.__version__,
        "sb3_contrib": sb3_contrib.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
    }
    try:
        result["redundant_avoid"] = metadata.version("redundant-avoid")
    except metadata.PackageNotFoundError:
        pass
    return result


def training_level(env_id: str) -> Any:
    """The :class:`~redundant_avoid_env.Level` that ``--env-id`` trains on: a level, or a training variant
    (``RedundantAvoidPenalized-v0``: its level under another reward); ``ValueError`` naming both otherwise."""
    from redundant_avoid_env import LEVELS, TRAINING_VARIANTS

    if env_id in TRAINING_VARIANTS:
        return TRAINING_VARIANTS[env_id]
    if env_id not in LEVELS:
        raise ValueError(f"--env-id must be a level {tuple(LEVELS)} or a training variant {tuple(TRAINING_VARIANTS)}, "
                         f"got {env_id!r}")
    return LEVELS[env_id]


def evaluation_env_id(env_id: str | None) -> str:
    """The level a run's policy acts and is evaluated in: ``env_id`` itself, its level for a training variant
    (which differs from it only in the reward), ``RedundantAvoid-v0`` without one."""
    from redundant_avoid_env import TRAINING_VARIANTS
    from redundant_avoid_env.levels import level_of_variant

    if env_id is None:
        return ENV_ID
    if env_id in TRAINING_VARIANTS:
        return level_of_variant(TRAINING_VARIANTS[env_id]).env_id
    return env_id


def level_hyperparams_key(path: Path, env_id: str, action_mode: str) -> str | None:
    """The entry of a level: ``<env_id>-<action_mode>``, else ``<env_id>``, else ``None`` (the default one)."""
    import yaml

    with Path(path).open() as file:
        document = yaml.safe_load(file) or {}
    for key in (f"{env_id}-{action_mode}", env_id):
        if key in document:
            return key
    return None


def export_policy(run: RunFolder, folder: Path, model: Any, normalizer: Any, config: dict[str, Any]) -> None:
    """Write the policy of ``model`` (and its frozen normaliser) into ``folder`` as mlp-v1, under ``config``."""
    from agents.policies.model_files import save_mlp_policy, sb3_to_mlp

    env_kwargs = config["env_kwargs"]
    if config.get("env_id") not in (None, "RedundantAvoid-v0"):  # a level's own arguments come with its env id
        from agents.training.demonstrations import level_policy_env_kwargs

        env_kwargs = level_policy_env_kwargs(config["env_id"], env_kwargs)
    save_mlp_policy(folder, sb3_to_mlp(model, normalizer), env_kwargs, trained_by="sb3",
                    source=f"train_ppo run {run.path.name}", env_id=config["env_id"], extra_config=config)




def resume_config(resume: Path) -> dict[str, Any]:
    """The training record of the run a checkpoint belongs to (the mlp-v1 keys of its last policy dropped)."""
    config_path = RunFolder.find_config(resume)
    config = RunFolder(config_path.parent).read_config() if config_path is not None else {}
    return {k: v for k, v in config.items() if k not in MLP_KEYS}


def command_line(argv: Sequence[str] | None) -> list[str]:
    """The command line of this training as config.json records it: runnable from the checkout's root, with no
    path of this machine (the interpreter is ``python``, the script relative)."""
    if argv is not None:
        return ["scripts/train_ppo.py", *argv]
    prog = sys.argv[0]
    if os.path.isabs(prog):
        relative = os.path.relpath(prog)
        prog = relative if not relative.startswith("..") else Path(prog).name
    return [prog, *sys.argv[1:]]


def hyperparams_name(path: Path) -> str:
    from agents.training.sb3 import HYPERPARAMS_DIR

    path = Path(path)
    shipped = path.resolve().parent == HYPERPARAMS_DIR.resolve()
    return str(Path(DEFAULT_HYPERPARAMS_NAME).parent / path.name) if shipped else str(path)


def build_model(config: TrainConfig, setup: Setup, run: RunFolder, replay_buffer: Path | None = None
                ) -> tuple[Any, Any, int, dict[str, Any] | None]:
    """``(model, train_env, train_seed, imitation statistics)``: a new model (a PPO one warm-started if asked) or
    the resumed one, with ``replay_buffer`` (a file saved with its checkpoint) loaded into it."""
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from agents.training.sb3 import algorithm_class, make_train_env

    hp, normalize = setup.hp, setup.hp["normalize"]
    algo_kwargs = dict(hp["algo_kwargs"])
    algorithm = algorithm_class(config.algo)
    imitation: dict[str, Any] | None = None
    if config.algo != "ppo" and (config.imitate is not None or config.dagger > 0 or config.demos is not None):
        raise ValueError(f"--imitate, --dagger and --demos warm-start a PPO policy, not --algo {config.algo}")
    if config.resume is None:
        train_env = make_train_env(setup.env_kwargs, setup.n_envs, config.seed, normalize,
                                   env_wrapper=config.env_wrapper)
        model = algorithm(hp["policy"], train_env, seed=config.seed, device="cpu", verbose=config.verbose,
                          **algo_kwargs)
        if config.imitate == "planner" or config.dagger > 0 or config.demos is not None:
            if config.imitate != "planner":
                raise ValueError("--dagger and --demos go with --imitate planner")
            imitation = clone_planner(config, model, train_env, setup.env_kwargs, run.path)
        elif config.imitate is not None:
            imitation = warm_start(config, model, train_env, setup.env_kwargs)
        return model, train_env, config.seed, imitation
    stats_path = RunFolder.find_vecnormalize(config.resume)
    if normalize is not None and stats_path is None:
        raise ValueError(f"--resume: {config.resume} was trained with VecNormalize but its statistics are missing "
                         f"(expected a matching *_vecnormalize_*_steps.pkl or {run.VECNORMALIZE} next to it)")
    train_env = make_train_env(setup.env_kwargs, setup.n_envs, None, normalize, normalize_stats=stats_path,
                               env_wrapper=config.env_wrapper)
    load_kwargs = {k: v for k, v in algo_kwargs.items() if k != "policy_kwargs"}
    model = algorithm.load(str(config.resume), env=train_env, device="cpu", verbose=config.verbose, **load_kwargs)
    if replay_buffer is not None:
        # Saved by this project's own run (--save-replay-buffer) beside the checkpoint --resume already trusts.
        model.load_replay_buffer(str(replay_buffer))
        print(f"--resume: loaded the replay buffer {replay_buffer} ({model.replay_buffer.size() * model.n_envs} "
              "transitions)", file=sys.stderr)
    elif isinstance(model, OffPolicyAlgorithm) and not config.refill_buffer:
        print(f"warning: --resume of a {config.algo.upper()} run starts with an empty replay buffer (SB3 keeps it out "
              "of model.zip; --refill-buffer N fills it with the policy's own steps first)", file=sys.stderr)
    # A resumed run draws other episodes than the first segment did (the seed moves on with the timesteps):
    # this seeds torch/numpy/random, the action space and (at the reset learn() does) the training env.
    train_seed = config.seed + int(model.num_timesteps)
    model.set_random_seed(train_seed)
    if config.refill_buffer:
        refill_replay_buffer(model, config.refill_buffer)
    wanted = algo_kwargs.get("policy_kwargs", {})
    # SAC adds its own entries (use_sde) to the saved policy_kwargs: only the asked ones must match.
    if any(model.policy_kwargs.get(key) != value for key, value in wanted.items()):
        print(f"warning: --resume keeps the model's policy_kwargs {model.policy_kwargs}, not {wanted}",
              file=sys.stderr)
    return model, train_env, train_seed, None


def refill_replay_buffer(model: Any, steps: int) -> None:
    """Collect ``steps`` env steps of ``model``'s own policy (sampled, as it explores) into its replay buffer,
    with no gradient step (SB3's ``gradient_steps=0``). A resumed off-policy run would otherwise start its updates
    on the first few thousand transitions only, a buffer SB3 does not save; two SAC runs resumed that way lost
    their policy."""
    gradient_steps = model.gradient_steps
    model.gradient_steps = 0
    try:
        model.learn(total_timesteps=steps, reset_num_timesteps=False, progress_bar=False)
    finally:
        model.gradient_steps = gradient_steps


def run_record(config: TrainConfig, setup: Setup, previous: dict[str, Any], segment: dict[str, Any],
               argv: list[str], imitation: dict[str, Any] | None) -> dict[str, Any]:
    """The run's ``config.json`` at its start (``status`` running; :func:`train` sets the final one)."""
    start_timesteps = segment["start_timesteps"]
    earlier = previous.get("segments", []) if config.resume is not None else []
    earlier = [s for s in earlier if s.get("end_timesteps", 0) <= start_timesteps]
    algo_kwargs = setup.hp["algo_kwargs"]
    acts_in = evaluation_env_id(config.env_id)
    record: dict[str, Any] = {
        "algo": config.algo.upper(),
        "env_id": acts_in,
        **({"training_env_id": config.env_id} if config.env_id not in (None, acts_in) else {}),
        "status": "running",
        "command": segment["command"],
        "argv": argv,
        "train_config": config.to_dict(),
        "action_mode": setup.action_mode,
        "scenario": config.scenario,
        "env_kwargs": setup.env_kwargs,
        "normalize": setup.hp["normalize"],
        "env_wrapper": config.env_wrapper,
        "deterministic": not config.stochastic,
        "seed": config.seed,
        "eval_seed": setup.eval_seed,
        "n_envs": setup.n_envs,
        "eval": {"freq": config.eval_freq, "episodes": config.eval_episodes, "n_envs": setup.eval_envs,
                 "env_kwargs": setup.eval_env_kwargs,
                 "deterministic": not config.stochastic, "at_start": config.eval_at_start},
        "checkpoint_freq": config.checkpoint_freq,
        "torch_threads": max(1, config.torch_threads),
        "hyperparams_file": hyperparams_name(setup.hyperparams_path),
        "hyperparams_key": setup.key,
        "hyperparams": {**setup.raw, "n_envs": setup.n_envs, "n_timesteps": setup.total_timesteps},
        "algo_kwargs": {k: (v if isinstance(v, (int, float, str, bool, dict, list, type(None))) else repr(v))
                        for k, v in algo_kwargs.items()},
        "policy": setup.hp["policy"],
        "requested_total_timesteps": setup.total_timesteps,
        "total_timesteps": start_timesteps,
        "wall_time_s": 0.0,
        "versions": versions(),
        "segments": [*earlier, segment],
    }
    if imitation is not None:
        record["imitation"] = imitation
    elif previous.get("imitation") is not None:
        record["imitation"] = previous["imitation"]
    if config.resume is not None:
        record["resumed_from"] = str(config.resume)
        record["wall_time_s"] = float(sum(s.get("wall_time_s", 0.0) for s in earlier))
    return record


def make_callbacks(config: TrainConfig, setup: Setup, run: RunFolder, eval_env: Any) -> tuple[list[Any], Any]:
    """``(callbacks, the evaluation callback or None)``: episode safety logging, evaluation, checkpoints."""
    from agents.training.callbacks import BufferPruningCheckpointCallback, EpisodeSafetyCallback, SafetyEvalCallback

    callbacks: list[Any] = [EpisodeSafetyCallback()]
    eval_callback = None
    if config.eval_freq > 0:
        eval_callback = SafetyEvalCallback(
            eval_env,
            n_eval_episodes=config.eval_episodes,
            eval_freq=max(config.eval_freq // setup.n_envs, 1),
            log_path=str(run.path),
            best_model_save_path=str(run.best),
            deterministic=not config.stochastic,
            verbose=config.verbose,
            eval_seed=setup.eval_seed,
            learning_curve_path=run.learning_curve_path,
            eval_at_start=config.eval_at_start,
            resume=config.resume is not None,
            config_path=run.path / run.CONFIG,
        )
        callbacks.append(eval_callback)
    if config.checkpoint_freq > 0:
        callbacks.append(BufferPruningCheckpointCallback(
            max(config.checkpoint_freq // setup.n_envs, 1), str(run.checkpoints), save_vecnormalize=True,
            save_replay_buffer=config.save_replay_buffer, verbose=min(config.verbose, 1),
            keep_buffers=config.replay_buffers_kept))
    return callbacks, eval_callback


def save_outputs(run: RunFolder, model: Any, record: dict[str, Any], replay_buffer: bool = False) -> None:
    """SB3's files (with ``replay_buffer``, the buffer too), the pickle-free policies (the run folder and ``best/``
    are mlp-v1 folders) and the figure."""
    from agents.training.sb3 import plot_learning_curve

    model.save(run.model_path)
    if replay_buffer:
        model.save_replay_buffer(str(run.path / RunFolder.REPLAY_BUFFER))
    normalizer = model.get_vec_normalize_env()
    if normalizer is not None:
        normalizer.save(str(run.vecnormalize_path))
    export_policy(run, run.path, model, normalizer, record)
    if run.best_model_path.is_file():
        from agents.policies.sb3_files import load_policy

        # best/ was written by this process's EvalCallback a moment ago: our own file, safe to unpickle.
        best_model, best_normalizer, _ = load_policy(run.best_model_path, trust_pickle=True)
        export_policy(run, run.best, best_model, best_normalizer, record)
    if run.learning_curve_path.is_file():
        try:
            plot_learning_curve(run.path)
        except (ImportError, ValueError) as error:
            print(f"no learning_curve.png: {error}", file=sys.stderr)


def _interrupt_on_sigterm() -> Any:
    """A ``kill`` (SIGTERM) ends training like Ctrl-C, so config.json gets a final status, not ``running``;
    returns the function that restores the previous handler (a no-op outside the main thread)."""
    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread (e.g. a Ray Tune trial): signals stay as they are
        return lambda: None
    return lambda: signal.signal(signal.SIGTERM, previous)


def train(config: TrainConfig, argv: Sequence[str] | None = None) -> RunFolder:
    """Train PPO, SAC or TQC as ``config`` says into the run folder ``config.out``; a bad setting is a ``ValueError``
    raised before anything is written. ``argv``: the command line to record (default: this process's)."""
    return train_run(config, argv)[0]


def train_run(config: TrainConfig, argv: Sequence[str] | None = None) -> tuple[RunFolder, dict[str, Any]]:
    """:func:`train`, with the run's final training record (config.json's content before the policy export
    replaced its ``env_kwargs`` by the policy's own)."""
    if config.out is None:
        raise ValueError("--out is required to train")
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import CSVOutputFormat
    from stable_baselines3.common.utils import configure_logger

    from agents.training.sb3 import make_eval_env

    torch.set_num_threads(max(1, config.torch_threads))
    started = time.time()
    previous: dict[str, Any] = {}
    integer_in_range("--replay-buffers-kept", config.replay_buffers_kept, 0)  # before any work
    if config.refill_buffer < 0:
        raise ValueError(f"--refill-buffer must be >= 0 env steps, got {config.refill_buffer}")
    if config.refill_buffer and config.resume is None:
        raise ValueError("--refill-buffer fills a resumed run's replay buffer; it needs --resume")
    buffer_options = [name for name, given in (("--refill-buffer", config.refill_buffer),
                                               ("--save-replay-buffer", config.save_replay_buffer)) if given]
    if buffer_options and config.algo == "ppo":
        raise ValueError(f"{buffer_options[0]} works on an off-policy algorithm's replay buffer (--algo sac or tqc); "
                         "PPO has none")
    if config.resume is not None:
        if not config.resume.is_file():
            raise ValueError(f"--resume: no model file at {config.resume}")
        if config.imitate is not None:
            raise ValueError("--imitate warm-starts a new run; a resumed one already has its policy")
        previous = resume_config(config.resume)
    setup = resolve_setup(config, previous)
    run = RunFolder(config.out)
    if config.resume is None and run.holds_run() and not config.overwrite:
        raise ValueError(f"{config.out} already holds a run ({run.CONFIG}); pass --resume CHECKPOINT, --overwrite "
                         "or another --out")
    run.path.mkdir(parents=True, exist_ok=True)
    # An off-policy checkpoint's buffer saved with it (--save-replay-buffer): loaded, and recorded in the segment.
    buffer = RunFolder.find_replay_buffer(config.resume) if config.resume is not None and config.algo != "ppo" else None
    model, train_env, train_seed, imitation = build_model(config, setup, run, buffer)
    eval_env = make_eval_env(setup.eval_env_kwargs, setup.eval_envs, setup.eval_seed, setup.hp["normalize"],
                             env_wrapper=config.env_wrapper)
    start_timesteps = int(model.num_timesteps)
    remaining = setup.total_timesteps - start_timesteps
    if remaining <= 0:
        raise ValueError(f"the model already has {start_timesteps} timesteps >= --total-timesteps "
                         f"{setup.total_timesteps}")
    fresh = config.resume is None
    tb_log_name = config.algo.upper()
    logger = configure_logger(config.verbose, str(run.path / "tb"), tb_log_name, reset_num_timesteps=fresh)
    csv_name = "progress.csv" if fresh else f"progress_from_{start_timesteps}.csv"
    logger.output_formats.append(CSVOutputFormat(str(run.path / csv_name)))
    model.set_logger(logger)

    words = command_line(argv)
    segment = {"command": shlex.join(["python", *words]),
               "resumed_from": str(config.resume) if config.resume is not None else None,
               "start_timesteps": start_timesteps, "train_seed": train_seed,
               "refill_buffer_steps": int(config.refill_buffer),
               "replay_buffer": str(buffer) if buffer is not None else None,
               "started_at": datetime.fromtimestamp(started, timezone.utc).isoformat(timespec="seconds")}
    record = run_record(config, setup, previous, segment, words, imitation)
    run.write_config(record)
    callbacks, eval_callback = make_callbacks(config, setup, run, eval_env)

    status = "finished"
    learn_started = time.time()
    restore = _interrupt_on_sigterm()
    try:
        model.learn(total_timesteps=remaining, callback=CallbackList(callbacks), tb_log_name=tb_log_name,
                    reset_num_timesteps=fresh, progress_bar=config.progress_bar)
    except KeyboardInterrupt:
        status = "interrupted"
        print("interrupted: saving the model as it is", file=sys.stderr)
    finally:
        restore()
    learn_time = time.time() - learn_started
    segment.update(end_timesteps=int(model.num_timesteps), wall_time_s=round(time.time() - started, 2),
                   learn_time_s=round(learn_time, 2),
                   fps=round((model.num_timesteps - start_timesteps) / max(learn_time, 1e-9), 1))
    record.update(status=status, total_timesteps=int(model.num_timesteps),
                  wall_time_s=round(float(sum(s.get("wall_time_s", 0.0) for s in record["segments"])), 2),
                  finished_at=datetime.now(timezone.utc).isoformat(timespec="seconds"))
    if eval_callback is not None and eval_callback.last_metrics:
        record["last_eval"] = eval_callback.last_metrics
        record["best_mean_reward"] = eval_callback.best_mean_reward
    save_outputs(run, model, record, replay_buffer=config.save_replay_buffer)
    train_env.close()
    eval_env.close()
    print(f"{status}: {model.num_timesteps} timesteps in {learn_time:.0f} s ({segment['fps']:.0f} steps/s incl. "
          f"evaluations); policy in {run.path} (pickle-free: evaluate --policy {run.path})")
    return run, record


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """The command line: parse, build the :class:`TrainConfig` (a resumed run's from its first one), :func:`train`;
    returns the final ``config.json`` content (``{}`` for ``--plot``)."""
    parser = build_parser(__doc__.split("\n\n")[0])
    args = parser.parse_args(argv)
    if args.plot is not None:
        from agents.training.sb3 import plot_learning_curve

        print(f"wrote {plot_learning_curve(args.plot)}")
        return {}
    try:
        if args.resume is not None:
            config = TrainConfig.from_run(args.resume, **given_options(parser, args))
        else:
            config = config_from_args(args)
        _, record = train_run(config, argv)
    except ValueError as error:
        parser.error(str(error))
    return record
