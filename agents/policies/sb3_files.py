"""Loading a saved Stable-Baselines3 PPO, SAC or TQC (sb3-contrib) model (a pickle) with its VecNormalize statistics
and run config.

Only with ``trust_pickle=True``: SB3's files are pickles. :func:`agents.policies.registry.resolve_policy` uses it for
an SB3 ``.zip``; the pickle-free route is a policy folder (:mod:`agents.policies.model_files`). Needs the ``train``
extra (stable-baselines3, torch).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
from sb3_contrib import TQC
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from agents.policies.model_files import PICKLE_WARNING, check_sb3_zip
from agents.policies.run_folder import RunFolder

__all__ = ["ALGORITHMS", "algorithm_of", "load_policy", "load_sb3"]

VECNORMALIZE_FILE = RunFolder.VECNORMALIZE
#: The SB3 algorithms a run may be trained with and loaded as, by the name ``--algo`` takes (rl-baselines3-zoo's).
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "tqc": TQC}


class _SpacesEnv(gym.Env):
    """A stand-in env with given spaces: VecNormalize.load needs an env, only its spaces matter to it."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        raise RuntimeError("stand-in env of a loaded VecNormalize: normalize observations with normalize_obs()")

    def step(self, action: Any) -> Any:
        raise RuntimeError("stand-in env of a loaded VecNormalize: normalize observations with normalize_obs()")


def algorithm_of(model_path: Path, config: dict[str, Any]) -> type[BaseAlgorithm]:
    """The SB3 class a ``model.zip`` was saved from: its run's ``config.json`` ``algo``, else the module of the
    policy class named in the archive's JSON ``data`` entry (read as JSON, nothing unpickled)."""
    algo = str(config.get("algo", "")).lower()
    if not algo:
        with zipfile.ZipFile(model_path) as archive:
            try:
                data = json.loads(archive.read("data"))
                module = str(data.get("policy_class", {}).get("__module__", ""))
            except (KeyError, ValueError, AttributeError):
                module = ""
        # An off-policy algorithm's policy lives in its own package (stable_baselines3.sac.policies,
        # sb3_contrib.tqc.policies); PPO's is SB3's common ActorCriticPolicy.
        algo = next((name for name in ALGORITHMS if f".{name}." in module), "ppo")
    if algo not in ALGORITHMS:
        raise ValueError(f"{model_path}: algo must be one of {tuple(ALGORITHMS)}, got {config.get('algo')!r}")
    return ALGORITHMS[algo]


def load_policy(
    path: str | Path, device: str = "cpu", vecnormalize_path: str | Path | None = None, *, trust_pickle: bool = False
) -> tuple[BaseAlgorithm, VecNormalize | None, dict[str, Any]]:
    """``(model, vecnormalize, config)`` of a saved PPO, SAC or TQC model (a ``.zip`` or a run folder with
    ``model.zip``; :func:`algorithm_of` says which).

    SB3's files are pickles: this unpickles them, so it runs only with ``trust_pickle=True`` (your own runs, e.g.
    to resume training). Evaluate pickle-free with :func:`agents.policies.registry.resolve_policy` on the run folder.
    A run trained with VecNormalize whose statistics are missing is a ``ValueError`` (its actions would be wrong).

    ``vecnormalize`` (``None`` if the run did not normalize) is frozen (``training=False``, ``norm_reward=False``)
    and bound to a stand-in env: use ``vecnormalize.normalize_obs(obs)`` on raw observations before
    ``model.predict``. ``config`` is the run's ``config.json`` (``{}`` if there is none); ``config["env_kwargs"]``
    (with ``action_mode``) rebuilds the env, e.g. with :func:`make_eval_env`.
    """
    model_path = check_sb3_zip(RunFolder.model_file(path))
    if not trust_pickle:
        raise ValueError(f"{model_path} {PICKLE_WARNING}")
    config_path = RunFolder.find_config(model_path)
    config: dict[str, Any] = RunFolder(config_path.parent).read_config() if config_path is not None else {}
    stats = Path(vecnormalize_path) if vecnormalize_path is not None else RunFolder.find_vecnormalize(model_path)
    if stats is None and config.get("normalize"):
        raise ValueError(f"{model_path} was trained with VecNormalize but no statistics were found next to it "
                         f"({VECNORMALIZE_FILE} or a matching checkpoint .pkl): its actions would be wrong")
    model = algorithm_of(model_path, config).load(str(model_path), device=device)
    normalizer: VecNormalize | None = None
    if stats is not None:
        spaces_env = DummyVecEnv([lambda: _SpacesEnv(model.observation_space, model.action_space)])
        normalizer = VecNormalize.load(str(stats), spaces_env)
        normalizer.training = False
        normalizer.norm_reward = False
    return model, normalizer, config


def load_sb3(path: str | Path, trust_pickle: bool = False, vecnormalize_path: str | Path | None = None,
             device: str = "cpu") -> tuple[BaseAlgorithm, VecNormalize | None, dict[str, Any]]:
    """``(model, vecnormalize or None, run config)`` of an SB3 PPO, SAC or TQC ``.zip``: :func:`load_policy` (which
    checks the archive first and refuses unless ``trust_pickle=True``) with the argument order of
    :mod:`agents.policies.model_files`."""
    return load_policy(path, device=device, vecnormalize_path=vecnormalize_path, trust_pickle=trust_pickle)
