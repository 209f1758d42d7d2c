"""Reusable pieces of SB3 training (PPO, SAC, TQC): hyperparameters, envs, saved policies, learning curves.

:func:`load_hyperparams` / :func:`resolve_hyperparams` read an rl-baselines3-zoo style YAML entry;
:func:`make_train_env` / :func:`make_eval_env` build ``VecMonitor(RedundantAvoidSB3VecEnv(...))``, optionally in a
``VecNormalize`` (the eval one frozen); :func:`load_policy` loads a saved SB3 model with its statistics and the
run's ``config.json``. SB3's files are pickles, so the SB3 loaders need ``trust_pickle=True``; to evaluate, use the
pickle-free run folder with :func:`agents.policies.registry.resolve_policy`. :func:`read_learning_curve` /
:func:`plot_learning_curve` read and draw ``learning_curve.csv``. Needs the ``train`` extra (stable-baselines3,
torch, pyyaml); the figure needs matplotlib.
"""

from __future__ import annotations

import copy
import csv
import inspect
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from agents.policies.env_wrappers import wrap_vec_env
from agents.policies.model_files import save_mlp_policy, sb3_to_mlp
from agents.policies.run_folder import RunFolder
from agents.policies.sb3_files import ALGORITHMS, load_policy, load_sb3
from agents.training.zoo_text import read_zoo_value
from redundant_avoid_env import ENV_ID
from redundant_avoid_env.sb3 import DEFAULT_INFO_KEYS, RedundantAvoidSB3VecEnv
from redundant_avoid_env.task import ACTION_MODES

__all__ = [
    "CONFIG_FILE",
    "ALGORITHMS",
    "DEFAULT_HYPERPARAMS",
    "ENV_ID",
    "LEARNING_CURVE_COLUMNS",
    "MONITOR_INFO_KEYWORDS",
    "algo_arg_names",
    "algorithm_class",
    "apply_overrides",
    "convert_sb3",
    "default_hyperparams",
    "hyperparams_key",
    "load_hyperparams",
    "load_policy",
    "load_sb3",
    "make_eval_env",
    "make_train_env",
    "make_vec_env",
    "parse_normalize",
    "parse_policy_kwargs",
    "parse_schedule",
    "plot_learning_curve",
    "read_learning_curve",
    "resolve_hyperparams",
]

#: Where each algorithm's zoo file lives: shipped as package data (agents/hyperparams/, also reachable as the
#: checkout's hyperparams/ link), one file per algorithm as in rl-baselines3-zoo.
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"
DEFAULT_HYPERPARAMS = HYPERPARAMS_DIR / "ppo.yml"
CONFIG_FILE = RunFolder.CONFIG
VECNORMALIZE_FILE = RunFolder.VECNORMALIZE
#: Episode-level info entries VecMonitor copies into ``info["episode"]`` (and so into ``model.ep_info_buffer``).
MONITOR_INFO_KEYWORDS = ("is_success", "collided", "n_collisions", "episode_min_clearance")
#: Columns of ``learning_curve.csv``, one row per evaluation.
LEARNING_CURVE_COLUMNS = (
    "timesteps", "success_rate", "collision_rate", "mean_reward", "std_reward", "mean_ep_length",
    "mean_min_clearance", "n_episodes", "eval_time_s", "wall_time_s",
)
#: Keys of a zoo entry that are not arguments of the algorithm's constructor.
ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs")
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
#: Constructor arguments set by the training script, not by the hyperparameter file.
RESERVED_PPO_ARGS = ("self", "policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model")
FLOAT_KEYS = ("gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm", "target_kl", "learning_rate",
              "clip_range", "clip_range_vf", "tau")
INT_KEYS = ("n_envs", "n_timesteps", "n_steps", "batch_size", "n_epochs", "sde_sample_freq", "stats_window_size",
            "buffer_size", "learning_starts", "gradient_steps", "target_update_interval")


# ----------------------------------------------------------------------------------------------------------
# Hyperparameters
# ----------------------------------------------------------------------------------------------------------


def hyperparams_key(action_mode: str, env_id: str = ENV_ID) -> str:
    """The YAML entry for ``action_mode``: ``"RedundantAvoid-v0-residual"`` etc."""
    return f"{env_id}-{action_mode}"


def env_id_of_key(key: str) -> str:
    """The env id of a hyperparameter entry: the key without a ``-<action_mode>`` suffix."""
    for mode in ACTION_MODES:
        if key.endswith("-" + mode):
            return key[: -len(mode) - 1]
    return key


def algorithm_class(algo: str) -> type[BaseAlgorithm]:
    """The SB3 class of ``algo`` (a key of :data:`ALGORITHMS`), or a ``ValueError`` naming the allowed ones."""
    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {tuple(ALGORITHMS)}, got {algo!r}")
    return ALGORITHMS[algo]


def default_hyperparams(algo: str = "ppo") -> Path:
    """The shipped zoo file of ``algo``: ``agents/hyperparams/<algo>.yml``."""
    algorithm_class(algo)
    return HYPERPARAMS_DIR / f"{algo}.yml"


def algo_arg_names(algo: str = "ppo") -> tuple[str, ...]:
    """Keyword arguments of ``algo``'s constructor (``PPO()``, ``SAC()``) a hyperparameter file may set."""
    parameters = inspect.signature(algorithm_class(algo).__init__).parameters
    return tuple(name for name in parameters if name not in RESERVED_PPO_ARGS)


def ppo_arg_names() -> tuple[str, ...]:
    """PPO() keyword arguments a hyperparameter file may set."""
    return algo_arg_names("ppo")


def load_hyperparams(
    path: str | Path = DEFAULT_HYPERPARAMS,
    key: str | None = None,
    action_mode: str | None = None,
    overrides: Iterable[str] = (),
) -> tuple[str, dict[str, Any]]:
    """``(key, entry)``: the raw entry of the YAML file (values as written), with ``--hp`` overrides applied.

    ``key`` defaults to ``RedundantAvoid-v0-<action_mode>``, falling back to ``RedundantAvoid-v0``.
    """
    path = Path(path)
    with path.open() as file:
        document = yaml.safe_load(file) or {}
    if not isinstance(document, dict):
        raise ValueError(f"{path}: expected a mapping of entries (env ids) at top level")
    if key is None:
        candidates = [hyperparams_key(action_mode)] if action_mode else []
        candidates.append(ENV_ID)
        key = next((c for c in candidates if c in document), None)
        if key is None:
            raise ValueError(f"{path} has no entry {' or '.join(map(repr, candidates))}; entries: {sorted(document)}")
    elif key not in document:
        raise ValueError(f"{path} has no entry {key!r}; entries: {sorted(document)}")
    from redundant_avoid_env import LEVEL_IDS, TRAINING_VARIANTS
    from redundant_avoid_env.levels import level_of_variant

    env_id = env_id_of_key(key)
    if env_id not in LEVEL_IDS and env_id not in TRAINING_VARIANTS:
        raise ValueError(f"entry {key!r} is for env {env_id!r}, not one of this package's levels {LEVEL_IDS} "
                         f"or training variants {tuple(TRAINING_VARIANTS)}")
    entry = document[key]
    if not isinstance(entry, dict):
        raise ValueError(f"{path}: entry {key!r} must be a mapping, got {type(entry).__name__}")
    if env_id in TRAINING_VARIANTS:
        # A variant's entry trains on the variant: its registered arguments beyond its level's (the reward) are
        # the entry's env arguments here, as the zoo gets them from the id (a zoo entry has no env_kwargs).
        variant = TRAINING_VARIANTS[env_id]
        level_kwargs = level_of_variant(variant).kwargs
        extra = {name: value for name, value in variant.kwargs.items() if level_kwargs.get(name) != value}
        entry = {**entry, "env_kwargs": {**extra, **(entry.get("env_kwargs") or {})}}
    return key, apply_overrides(entry, overrides)


def apply_overrides(entry: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """A copy of ``entry`` with ``KEY=VALUE`` overrides (``VALUE`` parsed as YAML; ``a.b=VALUE`` sets a nested key)."""
    result = copy.deepcopy(dict(entry))
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"--hp expects KEY=VALUE, got {item!r}")
        name, text = item.split("=", 1)
        name = name.strip()
        if not name:
            raise ValueError(f"--hp expects KEY=VALUE, got {item!r}")
        value = yaml.safe_load(text) if text.strip() else None
        *parents, leaf = name.split(".")
        target = result
        for parent in parents:
            child = target.get(parent)
            if child is None:
                child = target[parent] = {}
            if not isinstance(child, dict):
                raise ValueError(f"--hp {item!r}: {parent!r} is not a mapping")
            target = child
        target[leaf] = value
    return result


def _number(key: str, value: Any, kind: type) -> Any:
    """YAML 1.1 reads ``3e-4`` as a string: numbers given as strings become numbers."""
    if isinstance(value, bool):
        raise ValueError(f"{key} must be a number, got {value!r}")
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ValueError(f"{key} must be a number, got {value!r}") from None
    if kind is int:
        if float(value) != int(float(value)):
            raise ValueError(f"{key} must be an integer, got {value!r}")
        return int(float(value))
    return float(value)


def parse_schedule(key: str, value: Any) -> Any:
    """A zoo schedule: ``"lin_3e-4"`` decays linearly from 3e-4 (progress 1) to 0 (progress 0); a number stays
    constant. Returns SB3 schedule objects (picklable, importable from SB3 when the model is loaded)."""
    if callable(value) or value is None:
        return value
    if isinstance(value, str) and value.startswith("lin_"):
        initial = _number(key, value[4:], float)
        return LinearSchedule(start=initial, end=0.0, end_fraction=1.0)
    if isinstance(value, str) and value.startswith("const_"):
        return ConstantSchedule(_number(key, value[6:], float))
    number = _number(key, value, float)
    # A negative clip_range_vf disables it in the zoo; SB3 wants None for that.
    if key == "clip_range_vf" and number < 0:
        return None
    return number


def parse_policy_kwargs(value: Any) -> dict[str, Any]:
    """``policy_kwargs`` as in the zoo: a dict or a string such as ``"dict(log_std_init=-2, net_arch=[64, 64],
    activation_fn=nn.ReLU)"``, read without ``eval`` (:mod:`agents.training.zoo_text`: a hyperparameter file may come
    from elsewhere)."""
    if value is None:
        return {}
    if isinstance(value, str):
        value = read_zoo_value("policy_kwargs", value)
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs must be a dict or a string evaluating to one, got {value!r}")
    return dict(value)


def parse_normalize(value: Any, gamma: float | None = None) -> dict[str, Any] | None:
    """``normalize`` as in the zoo: ``False``/``None`` (no VecNormalize), ``True`` (VecNormalize defaults: obs and
    reward) or a dict / string dict of VecNormalize kwargs. Returns the kwargs or ``None``. ``gamma`` (the PPO
    discount) is passed to VecNormalize as the zoo does, unless given."""
    if value is None or value is False:
        return None
    if value is True:
        kwargs: dict[str, Any] = {}
    elif isinstance(value, str):
        if value.strip().lower() in ("true", "false"):
            return parse_normalize(value.strip().lower() == "true", gamma)
        kwargs = read_zoo_value("normalize", value)
    elif isinstance(value, dict):
        kwargs = dict(value)
    else:
        raise ValueError(f"normalize must be a bool, a dict or a string dict, got {value!r}")
    if not isinstance(kwargs, dict):
        raise ValueError(f"normalize must evaluate to a dict, got {kwargs!r}")
    allowed = set(inspect.signature(VecNormalize.__init__).parameters) - {"self", "venv"}
    unknown = set(kwargs) - allowed
    if unknown:
        raise ValueError(f"normalize has unknown VecNormalize arguments {sorted(unknown)}; allowed: {sorted(allowed)}")
    if gamma is not None:
        kwargs.setdefault("gamma", gamma)
    return kwargs


def resolve_hyperparams(entry: Mapping[str, Any], algo: str = "ppo") -> dict[str, Any]:
    """A raw entry to ``{"n_envs", "n_timesteps", "policy", "normalize" (VecNormalize kwargs or None),
    "env_kwargs", "algo_kwargs"}`` with schedules and ``policy_kwargs`` parsed; ``algo_kwargs`` are the
    constructor arguments of ``algo``. Unknown keys raise. A zoo ``train_freq`` list (``[1, "episode"]``)
    becomes the tuple SB3 wants."""
    entry = dict(entry)
    allowed = set(ZOO_KEYS) | set(algo_arg_names(algo))
    unknown = sorted(set(entry) - allowed)
    if unknown:
        raise ValueError(f"unknown hyperparameters {unknown}; allowed: {sorted(allowed)}")
    algo_kwargs: dict[str, Any] = {}
    for key, value in entry.items():
        if key in ZOO_KEYS:
            continue
        if key in SCHEDULE_KEYS:
            value = parse_schedule(key, value)
        elif key == "policy_kwargs":
            value = parse_policy_kwargs(value)
        elif key in FLOAT_KEYS and value is not None:
            value = _number(key, value, float)
        elif key in INT_KEYS and value is not None:
            value = _number(key, value, int)
        elif key == "train_freq" and isinstance(value, list):
            value = tuple(value)
        algo_kwargs[key] = value
    env_kwargs = entry.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"env_kwargs must be a mapping, got {env_kwargs!r}")
    gamma = algo_kwargs.get("gamma")
    return {
        "n_envs": _number("n_envs", entry.get("n_envs", 1), int),
        "n_timesteps": _number("n_timesteps", entry["n_timesteps"], int) if "n_timesteps" in entry else None,
        "policy": entry.get("policy", "MlpPolicy"),
        "normalize": parse_normalize(entry.get("normalize", False), gamma),
        "env_kwargs": dict(env_kwargs),
        "algo_kwargs": algo_kwargs,
    }


# ----------------------------------------------------------------------------------------------------------
# Envs
# ----------------------------------------------------------------------------------------------------------


def make_vec_env(
    env_kwargs: Mapping[str, Any],
    n_envs: int,
    seed: int | None,
    info_keys: Sequence[str] | None = DEFAULT_INFO_KEYS,
    env_wrapper: Mapping[str, Mapping[str, Any]] | None = None,
) -> VecMonitor:
    """``VecMonitor(RedundantAvoidSB3VecEnv(n_envs, **env_kwargs))`` seeded with ``seed`` (sub-env ``i``:
    ``seed + i``) at its next reset, with :data:`MONITOR_INFO_KEYWORDS` in the episode infos; with ``env_wrapper``
    (``{name: settings}``, e.g. ``{"shield": {...}}``) inside the monitor (:mod:`agents.policies.env_wrappers`)."""
    keys = None if info_keys is None else tuple(dict.fromkeys((*info_keys, *MONITOR_INFO_KEYWORDS)))
    venv: VecEnv = RedundantAvoidSB3VecEnv(num_envs=n_envs, info_keys=keys, **dict(env_kwargs))
    if seed is not None:
        venv.seed(int(seed))
    venv = wrap_vec_env(venv, env_wrapper)
    return VecMonitor(venv, info_keywords=MONITOR_INFO_KEYWORDS)


def make_train_env(
    env_kwargs: Mapping[str, Any],
    n_envs: int,
    seed: int | None,
    normalize: Mapping[str, Any] | None = None,
    normalize_stats: str | Path | None = None,
    env_wrapper: Mapping[str, Mapping[str, Any]] | None = None,
) -> VecEnv:
    """The training env: :func:`make_vec_env`, in ``VecNormalize(**normalize)`` if ``normalize`` is not ``None``
    (statistics loaded from ``normalize_stats`` if given, e.g. to resume)."""
    venv: VecEnv = make_vec_env(env_kwargs, n_envs, seed, env_wrapper=env_wrapper)
    if normalize_stats is not None:
        normalizer = VecNormalize.load(str(normalize_stats), venv)
        normalizer.training = True
        if normalize is not None and "norm_reward" in normalize:
            normalizer.norm_reward = bool(normalize["norm_reward"])
        return normalizer
    if normalize is not None:
        return VecNormalize(venv, training=True, **dict(normalize))
    return venv


def make_eval_env(
    env_kwargs: Mapping[str, Any],
    n_envs: int,
    seed: int | None,
    normalize: Mapping[str, Any] | None = None,
    env_wrapper: Mapping[str, Mapping[str, Any]] | None = None,
) -> VecEnv:
    """An evaluation env like the training one: if ``normalize`` is not ``None`` it is wrapped in a frozen
    ``VecNormalize`` (``training=False``, ``norm_reward=False``) whose statistics EvalCallback syncs from the
    training env before each evaluation (``sync_envs_normalization``)."""
    venv: VecEnv = make_vec_env(env_kwargs, n_envs, seed, env_wrapper=env_wrapper)
    if normalize is not None:
        kwargs = {**dict(normalize), "norm_reward": False}
        venv = VecNormalize(venv, training=False, **kwargs)
    return venv


# ----------------------------------------------------------------------------------------------------------
# Saved policies
# ----------------------------------------------------------------------------------------------------------


def convert_sb3(path: str | Path, out: str | Path | None = None, trust_pickle: bool = False,
                deterministic: bool | None = None) -> Path:
    """Convert an SB3 model (a ``.zip`` or run folder, with its ``vecnormalize.pkl`` and ``config.json``) into an
    ``mlp-v1`` folder ``out`` (default: the model's folder, next to the SB3 files). Unpickles the SB3 files once,
    so ``trust_pickle`` must be ``True``; the run's ``config.json`` is kept with the format's keys added.
    ``deterministic`` (``None``: the run's own) is how the folder deploys: the mean action, or sampled."""
    model, normalizer, config = load_sb3(path, trust_pickle=trust_pickle)
    if config.get("status") == "running":  # a snapshot of an unfinished run: the policy file's status is final
        config = {**config, "status": "stopped"}
    if deterministic is not None:
        config = {**config, "deterministic": bool(deterministic)}
    model_path = RunFolder.model_file(path)
    policy = sb3_to_mlp(model, normalizer)
    expected = int(np.prod(model.observation_space.shape))
    if policy.observation_dim != expected:
        raise ValueError(f"{model_path}: the converted policy takes {policy.observation_dim} inputs, the model's "
                         f"observation space {expected}")
    env_kwargs = dict(config.get("env_kwargs") or {})
    if "action_mode" not in env_kwargs and "action_mode" in config:
        env_kwargs["action_mode"] = config["action_mode"]
    target = Path(out) if out is not None else model_path.parent
    source = f"converted from the Stable-Baselines3 {type(model).__name__} {model_path.name}"
    if normalizer is not None:
        source += " and its VecNormalize statistics"
    return save_mlp_policy(target, policy, env_kwargs, trained_by="sb3", source=source,
                           env_id=str(config.get("env_id", "RedundantAvoid-v0")), extra_config=config)


# ----------------------------------------------------------------------------------------------------------
# Learning curve
# ----------------------------------------------------------------------------------------------------------


def read_learning_curve(path: str | Path) -> dict[str, np.ndarray]:
    """``learning_curve.csv`` (a file or a run folder) as columns of floats."""
    path = Path(path)
    if path.is_dir():
        path = path / "learning_curve.csv"
    with path.open(newline="") as file:
        rows = list(csv.DictReader(file))
    columns = rows[0].keys() if rows else LEARNING_CURVE_COLUMNS
    return {c: np.array([float(r[c]) if r[c] not in ("", None) else np.nan for r in rows]) for c in columns}


def plot_learning_curve(run_dir: str | Path, out: str | Path | None = None, title: str | None = None) -> Path:
    """Draw ``learning_curve.png`` (eval success and collision rate vs timesteps) of a run; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    curve = read_learning_curve(run_dir)
    if not len(curve.get("timesteps", [])):
        raise ValueError(f"{run_dir}/learning_curve.csv has no evaluations yet")
    if title is None:
        mode = RunFolder(run_dir).read_config().get("action_mode", "")
        title = f"PPO on {ENV_ID}" + (f" ({mode})" if mode else "")
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    ax.plot(curve["timesteps"], 100 * curve["success_rate"], marker="o", ms=3, label="success rate")
    if "collision_rate" in curve:
        ax.plot(curve["timesteps"], 100 * curve["collision_rate"], marker="s", ms=3, label="collision rate")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("% of evaluation episodes")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(loc="center right")
    ax.set_title(title)
    fig.tight_layout()
    target = Path(out) if out is not None else run_dir / "learning_curve.png"
    fig.savefig(target)
    plt.close(fig)
    return target
