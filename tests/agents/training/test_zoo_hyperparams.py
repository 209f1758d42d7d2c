"""agents/hyperparams/ppo.yml is loadable by rl-baselines3-zoo as it is: one entry per registered env id, with the
zoo's own key names and value syntax only; and this project's load_hyperparams still reads it."""

from __future__ import annotations

import inspect

import pytest
import torch as th
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize
from torch import nn

from agents.training.sb3 import DEFAULT_HYPERPARAMS, load_hyperparams, resolve_hyperparams
from redundant_avoid_env import LEVEL_IDS, TRAINING_VARIANTS

#: Keys the zoo's ExperimentManager consumes itself (the rest go to the algorithm's constructor).
ZOO_OWN_KEYS = {"n_envs", "n_timesteps", "policy", "normalize", "policy_kwargs", "frame_stack", "env_wrapper",
                "vec_env_wrapper", "callback", "monitor_kwargs", "noise_type", "noise_std", "replay_buffer_kwargs",
                "replay_buffer_class", "post_process"}
ZOO_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
PPO_ARGS = set(inspect.signature(PPO.__init__).parameters) - {"self", "env", "_init_setup_model"}


@pytest.fixture(scope="module")
def document() -> dict:
    # The zoo reads the file with PyYAML (anchors and merge keys resolved as here).
    with DEFAULT_HYPERPARAMS.open() as file:
        return yaml.safe_load(file)


@pytest.mark.parametrize("env_id", LEVEL_IDS)
def test_one_zoo_entry_per_registered_env_id(document: dict, env_id: str) -> None:
    entry = document[env_id]
    unknown = set(entry) - ZOO_OWN_KEYS - PPO_ARGS
    assert not unknown, f"{env_id}: keys neither the zoo's nor PPO()'s: {unknown}"
    assert "env_kwargs" not in entry  # the zoo takes env arguments from --env-kwargs, never from the file
    assert int(float(entry["n_timesteps"])) > 0 and int(entry["n_envs"]) >= 1
    assert entry["policy"] == "MlpPolicy"
    for key in ZOO_SCHEDULE_KEYS:
        value = entry.get(key)
        if isinstance(value, str):  # the zoo splits "<schedule>_<initial>" once on "_"
            schedule, initial = value.split("_")
            assert schedule == "lin" and float(initial) > 0
    # The zoo evaluates these strings as Python (dict/nn/th in scope).
    normalize = entry.get("normalize", False)
    if isinstance(normalize, str):
        kwargs = eval(normalize, {"dict": dict})  # noqa: S307 - our own file, as the zoo does
        assert set(kwargs) <= set(inspect.signature(VecNormalize.__init__).parameters)
    policy_kwargs = eval(entry["policy_kwargs"], {"dict": dict, "nn": nn, "th": th})  # noqa: S307
    assert isinstance(policy_kwargs, dict)


def test_zoo_entries_cover_exactly_the_levels(document: dict) -> None:
    env_entries = [key for key in document if key in LEVEL_IDS]
    assert env_entries == list(LEVEL_IDS)
    # Other entries are this project's (suffixed by an action mode), never an unregistered env id the zoo could pick.
    assert all(key.rsplit("-", 1)[-1] in ("residual", "joint_velocity", "end_effector", "end_effector_null_space")
               for key in set(document) - set(LEVEL_IDS))


def test_project_loader_reads_every_entry(document: dict) -> None:
    for key in document:
        _, raw = load_hyperparams(key=key)
        hp = resolve_hyperparams(raw)
        assert hp["n_envs"] >= 1 and callable(hp["algo_kwargs"]["learning_rate"])
    key, raw = load_hyperparams(action_mode="residual")
    assert key == "RedundantAvoid-v0-residual" and raw["env_kwargs"] == {"residual_scale": 0.5}
    key, raw = load_hyperparams(action_mode="joint_velocity")
    assert key == "RedundantAvoid-v0" and "env_kwargs" not in raw


def test_zoo_preprocessing_when_installed(document: dict) -> None:
    exp_manager = pytest.importorskip("rl_zoo3.exp_manager")
    for env_id in LEVEL_IDS:
        hyperparams = exp_manager.ExperimentManager._preprocess_schedules(dict(document[env_id]))
        assert callable(hyperparams["learning_rate"])


@pytest.mark.parametrize("algo", ["sac", "tqc"])
def test_the_off_policy_files_are_zoo_shaped_too(algo: str) -> None:
    from agents.training.sb3 import ALGORITHMS, default_hyperparams

    with default_hyperparams(algo).open() as file:
        document = yaml.safe_load(file)
    algo_args = set(inspect.signature(ALGORITHMS[algo].__init__).parameters) - {"self", "env", "_init_setup_model"}
    zoo_entries = [key for key in document if key in LEVEL_IDS or key in TRAINING_VARIANTS]
    assert zoo_entries == ["RedundantAvoid-v0", "RedundantAvoidPenalized-v0"]
    for key in zoo_entries:
        entry = document[key]
        assert not set(entry) - ZOO_OWN_KEYS - algo_args and "env_kwargs" not in entry
        assert isinstance(eval(entry["policy_kwargs"], {"dict": dict, "nn": nn, "th": th}), dict)  # noqa: S307
    assert document["RedundantAvoid-v0-end_effector"]["env_kwargs"]["terminate_on_collision"] is True
