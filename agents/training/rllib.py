"""Ray on RedundantAvoid: RLlib PPO, its episode metrics and checkpoints, an export of the trained policy to the
pickle-free ``redundant-avoid/mlp-v1`` folder, and a Ray Tune trainable over the project's SB3 training.

Needs the ``rllib`` extra (``bash scripts/setup.sh rllib`` makes ``.venv-rllib``: ``ray[rllib]`` pins
``gymnasium==1.2.2``). Importing this module without Ray raises ``ImportError``. RLlib vectorizes the *single* env
itself (next-step autoreset, which its sampler assumes); the env is named ``"redundant_avoid_env:<id>"`` so that
every env-runner process imports the package (and so registers the ids) before making it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import ray  # noqa: F401 - fail early and clearly where the rllib extra is missing
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

from agents.evaluation.reports import wilson_interval
from agents.policies.model_files import FORMAT as MLP_V1_FORMAT
from agents.policies.model_files import MlpPolicy, save_mlp_policy

__all__ = [
    "EPISODE_METRICS",
    "MLP_V1_FORMAT",
    "actor_layers",
    "export_mlp_v1",
    "load_module",
    "log_episode_metrics",
    "ppo_config",
    "rllib_deterministic_actions",
    "sb3_ppo_trial",
    "train",
    "wilson_interval",
    "worker_env_id",
]

#: The ``info`` entries of an episode's last step that :func:`log_episode_metrics` logs (mean over episodes).
EPISODE_METRICS = ("is_success", "collided", "episode_min_clearance")
_ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu"}


def worker_env_id(env_id: str) -> str:
    """``env_id`` in Gymnasium's ``module:id`` form, so that ``gym.make`` imports the package in the process that makes
    the env (RLlib's env runners are other processes, possibly on other machines)."""
    return env_id if ":" in env_id else f"redundant_avoid_env:{env_id}"


def log_episode_metrics(*, episode: Any, metrics_logger: Any = None, env_runner: Any = None, **kwargs: Any) -> None:
    """RLlib ``on_episode_end`` callback: log :data:`EPISODE_METRICS` from the episode's last ``info``."""
    if metrics_logger is None:
        return
    info = episode.get_infos(-1)
    window = getattr(getattr(env_runner, "config", None), "metrics_num_episodes_for_smoothing", 100)
    for key in EPISODE_METRICS:
        if key in info:
            metrics_logger.log_value(key, float(info[key]), reduce="mean", window=window)


def ppo_config(
    env_id: str = "RedundantAvoid-v0",
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    num_env_runners: int = 0,
    num_envs_per_env_runner: int = 8,
    hidden_sizes: Sequence[int] = (128, 128),
    activation: str = "tanh",
    train_batch_size: int = 4000,
    minibatch_size: int = 500,
    num_epochs: int = 10,
    lr: float = 3e-4,
    gamma: float = 0.99,
    lambda_: float = 0.95,
    seed: int = 0,
) -> PPOConfig:
    """RLlib PPO on ``env_id`` (built with ``env_kwargs``): ``num_env_runners`` sampling processes (0: sample in the
    driver) of ``num_envs_per_env_runner`` envs each, separate actor and critic MLPs of ``hidden_sizes``."""
    if activation not in _ACTIVATIONS.values():
        raise ValueError(f"activation must be one of {sorted(_ACTIVATIONS.values())}, got {activation!r}")
    for name, value in (("num_env_runners", num_env_runners), ("num_envs_per_env_runner", num_envs_per_env_runner),
                        ("train_batch_size", train_batch_size), ("minibatch_size", minibatch_size),
                        ("num_epochs", num_epochs)):
        if isinstance(value, bool) or not isinstance(value, int) or value < (0 if name == "num_env_runners" else 1):
            raise ValueError(f"{name} must be an integer >= {0 if name == 'num_env_runners' else 1}, got {value!r}")
    if minibatch_size > train_batch_size:
        raise ValueError(f"minibatch_size ({minibatch_size}) must be <= train_batch_size ({train_batch_size})")
    return (
        PPOConfig()
        .environment(env=worker_env_id(env_id), env_config=dict(env_kwargs or {}))
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=num_envs_per_env_runner,
            gym_env_vectorize_mode="sync",  # RLlib's own vectorization of the single env: next-step autoreset
        )
        .training(
            train_batch_size_per_learner=train_batch_size,
            minibatch_size=minibatch_size,
            num_epochs=num_epochs,
            lr=lr,
            gamma=gamma,
            lambda_=lambda_,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=list(hidden_sizes), fcnet_activation=activation,
                                                   vf_share_layers=False))
        .callbacks(on_episode_end=log_episode_metrics)
        .debugging(seed=seed)
    )


def train(
    algo: Any,
    iterations: int,
    checkpoint_dir: str | Path | None = None,
    checkpoint_every: int = 0,
    on_result: Callable[[int, dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """``iterations`` calls of ``algo.train()``; a checkpoint in ``checkpoint_dir/iter_NNNN`` every
    ``checkpoint_every`` iterations (0: none) and ``checkpoint_dir/final`` at the end. Returns each iteration's
    summary (see :func:`summary`)."""
    summaries = []
    if checkpoint_dir is not None:
        checkpoint_dir = Path(checkpoint_dir).resolve()  # RLlib takes a relative path for a URI with no scheme
    for i in range(1, iterations + 1):
        result = algo.train()
        row = summary(result)
        row["iteration"] = i
        summaries.append(row)
        if on_result is not None:
            on_result(i, row)
        if checkpoint_dir is not None and checkpoint_every and i % checkpoint_every == 0:
            algo.save_to_path(str(Path(checkpoint_dir) / f"iter_{i:04d}"))
    if checkpoint_dir is not None:
        algo.save_to_path(str(Path(checkpoint_dir) / "final"))
    return summaries


def summary(result: Mapping[str, Any]) -> dict[str, Any]:
    """The figures of one ``algo.train()`` result worth printing: steps, episodes, return and :data:`EPISODE_METRICS`
    (NaN where no episode ended yet)."""
    runners = result.get("env_runners", {})

    def get(key: str) -> float:
        value = runners.get(key)
        return float(value) if value is not None else math.nan

    row = {
        "env_steps": int(runners.get("num_env_steps_sampled_lifetime", 0) or 0),
        "episodes": int(runners.get("num_episodes_lifetime", 0) or 0),
        "episode_return_mean": get("episode_return_mean"),
        "episode_len_mean": get("episode_len_mean"),
    }
    row.update({key: get(key) for key in EPISODE_METRICS})
    return row


def load_module(checkpoint: str | Path) -> Any:
    """The default policy's RLModule from an algorithm checkpoint folder (as written by :func:`train`)."""
    from ray.rllib.core import DEFAULT_MODULE_ID
    from ray.rllib.core.rl_module.rl_module import RLModule

    path = Path(checkpoint) / "learner_group" / "learner" / "rl_module" / DEFAULT_MODULE_ID
    if not path.is_dir():
        raise ValueError(f"checkpoint {checkpoint!s} has no {path.relative_to(checkpoint)}: not an RLlib algorithm "
                         "checkpoint of a single-agent PPO")
    return RLModule.from_checkpoint(path)


def actor_layers(module: Any) -> tuple[list[tuple[np.ndarray, np.ndarray]], str]:
    """The deterministic actor of RLlib's default PPO torch module as ``([(weight (out, in), bias (out,)), ...],
    activation)``: the actor encoder's layers, then the policy head's, the last one cut to the Gaussian mean (the
    first half of its outputs). Raises ``ValueError`` for a module this format cannot hold."""
    import torch.nn as nn

    encoder = module.encoder
    actor = getattr(encoder, "actor_encoder", None) or getattr(encoder, "encoder", None)
    if actor is None or not hasattr(module, "pi"):
        raise ValueError(f"not RLlib's default PPO module (no actor encoder / pi head): {type(module).__name__}")
    sequence = []
    for part in (actor, module.pi):
        for leaf in part.modules():
            if next(leaf.children(), None) is not None:
                continue  # containers
            if isinstance(leaf, nn.Linear):
                sequence.append(leaf)
            elif type(leaf).__name__ in _ACTIVATIONS:
                sequence.append(_ACTIVATIONS[type(leaf).__name__])
            elif isinstance(leaf, nn.Identity):
                continue
            else:
                raise ValueError(f"the mlp-v1 format holds Linear layers and one activation; found {leaf!r}")
    linears = [m for m in sequence if not isinstance(m, str)]
    activations = {m for m in sequence if isinstance(m, str)}
    pattern_ok = bool(linears) and all(
        isinstance(m, str) == (i % 2 == 1) for i, m in enumerate(sequence)
    ) and not isinstance(sequence[-1], str)
    if not pattern_ok or len(activations) > 1:
        raise ValueError(f"expected Linear (activation Linear)* with one activation, got {sequence}")
    layers = [(m.weight.detach().cpu().numpy().astype(np.float32), m.bias.detach().cpu().numpy().astype(np.float32))
              for m in linears]
    n_act = int(np.prod(module.action_space.shape))
    weight, bias = layers[-1]
    if weight.shape[0] == 2 * n_act:  # mean and log-std; free_log_std modules output the mean only
        layers[-1] = (weight[:n_act].copy(), bias[:n_act].copy())
    elif weight.shape[0] != n_act:
        raise ValueError(f"policy head outputs {weight.shape[0]} values for a {n_act}-dim action")
    return layers, (activations.pop() if activations else "tanh")


def rllib_deterministic_actions(module: Any, observations: np.ndarray) -> np.ndarray:
    """RLlib's own deterministic actions for a batch of observations: ``forward_inference``, the action distribution's
    deterministic sample, then RLlib's ``unsquash_action`` into the action space (what its env runners send to the env
    with ``explore=False``)."""
    import torch
    from ray.rllib.utils.spaces.space_utils import unsquash_action

    with torch.no_grad():
        out = module.forward_inference({"obs": torch.as_tensor(np.asarray(observations, dtype=np.float32))})
    dist = module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
    actions = dist.to_deterministic().sample().cpu().numpy()
    return np.stack([unsquash_action(a, module.action_space) for a in actions]).astype(np.float32)


def export_mlp_v1(
    module: Any,
    path: str | Path,
    *,
    env_id: str = "RedundantAvoid-v0",
    env_kwargs: Mapping[str, Any] | None = None,
    source: str = "",
    check_observations: np.ndarray | None = None,
) -> Path:
    """Write ``module``'s deterministic policy as a ``redundant-avoid/mlp-v1`` folder at ``path`` (``config.json`` +
    ``weights.safetensors``; no pickle). Before writing, the numpy forward of the exported layers is checked against
    :func:`rllib_deterministic_actions` on ``check_observations`` (default: 256 samples of the observation space);
    a mismatch above 1e-5 raises ``RuntimeError``. Returns ``path``."""
    layers, activation = actor_layers(module)
    obs_dim = int(np.prod(module.observation_space.shape))
    if layers[0][0].shape[1] != obs_dim:
        raise ValueError(f"first layer takes {layers[0][0].shape[1]} inputs, observation has {obs_dim}")
    policy = MlpPolicy([w for w, _ in layers], [b for _, b in layers], activation)
    if check_observations is None:
        space = module.observation_space
        rng = np.random.default_rng(0)
        low = np.maximum(space.low, -10.0)
        high = np.minimum(space.high, 10.0)
        check_observations = rng.uniform(low, high, (256, obs_dim)).astype(np.float32)
    error = float(np.max(np.abs(policy(check_observations) - rllib_deterministic_actions(module, check_observations))))
    if not error <= 1e-5:
        raise RuntimeError(f"exported policy differs from RLlib's deterministic actions by {error:.3g}")
    return save_mlp_policy(path, policy, dict(env_kwargs or {}), trained_by="rllib", source=source,
                           env_id=env_id.split(":", 1)[-1])


def sb3_ppo_trial(config: Mapping[str, Any]) -> None:
    """Ray Tune trainable: SB3 PPO on ``RedundantAvoid-v0``.

    ``config``: ``action_mode`` (the ``hyperparams/ppo.yml`` entry ``RedundantAvoid-v0-<action_mode>``), ``hp`` (values
    written over that entry: the sampled hyperparameters, plus fixed ones such as ``n_timesteps``), ``chunks`` (reports
    per trial, default 1), ``eval_episodes``, ``eval_seed`` (validation episodes, the same for every trial; never the
    test seeds), ``seed``, ``out`` (the run folder; default a new temporary one). It is one
    :func:`agents.training.train.train` run, resumed after each chunk. Reports ``success_rate``,
    ``success_low``/``success_high`` (Wilson 95 %), ``collision_rate``, ``timesteps`` after each chunk."""
    import json
    import tempfile

    from ray import tune

    from agents.evaluation.harness import run_episodes
    from agents.policies.registry import resolve_policy
    from agents.training.config import TrainConfig
    from agents.training.sb3 import load_hyperparams, resolve_hyperparams
    from agents.training.train import train_run

    action_mode = str(config.get("action_mode", "residual"))
    # The sampled values as --hp items (JSON is YAML): the trial is one `train` run, resumed after each chunk.
    hp_items = tuple(f"{key}={json.dumps(value)}" for key, value in dict(config.get("hp") or {}).items())
    _, entry = load_hyperparams(action_mode=action_mode, overrides=hp_items)
    total = int(resolve_hyperparams(entry)["n_timesteps"] or 0)
    chunks = max(1, int(config.get("chunks", 1)))
    out = Path(config.get("out") or tempfile.mkdtemp(prefix="sb3_ppo_trial_"))
    # One CPU per trial (torch_threads 1): PPO's small MLPs gain nothing from more threads.
    train_config = TrainConfig(action_mode=action_mode, hp=hp_items, seed=int(config.get("seed", 0)), out=out,
                               overwrite=True, eval_freq=0, checkpoint_freq=0, torch_threads=1,
                               progress_bar=False, verbose=0)
    for chunk in range(1, chunks + 1):
        run, record = train_run(train_config.replace(total_timesteps=total * chunk // chunks), argv=())
        train_config = train_config.replace(resume=run.model_path, overwrite=False)
        result = run_episodes(resolve_policy(run.path), int(config.get("eval_episodes", 200)),
                              int(config.get("eval_seed", 555)), record["env_kwargs"])
        n = len(result.results.success)
        wins = int(np.sum(result.results.success))
        low, high = wilson_interval(wins, n)
        tune.report({
            "success_rate": wins / n, "success_low": low, "success_high": high,
            "collision_rate": float(np.mean(result.results.collided)), "eval_episodes": n,
            "timesteps": int(record["total_timesteps"]),
        })
