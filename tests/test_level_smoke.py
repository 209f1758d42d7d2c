"""CI smoke tests of the levels and the shipped models (fast).

* Every model folder under ``models/`` (found by globbing ``models/*/config.json``, so new models are covered
  without editing this file) loads pickle-free (``redundant-avoid/mlp-v1``) and runs a few steps on the level
  its config names, through the policy resolver.
* Every registered level trains PPO for a few thousand steps with the project's training functions and the
  level's own hyperparameter entry (tiny ``n_steps``).
"""

from __future__ import annotations

import json
import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from redundant_avoid_env import LEVEL_IDS, LEVELS

ROOT = Path(__file__).resolve().parents[1]
MODEL_CONFIGS = sorted((ROOT / "models").glob("*/config.json"))


def test_models_are_found() -> None:
    assert MODEL_CONFIGS, "no models/*/config.json"


@pytest.mark.parametrize("config_path", MODEL_CONFIGS, ids=[p.parent.name for p in MODEL_CONFIGS])
def test_shipped_model_loads_pickle_free_and_runs_on_its_level(config_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    from agents.policies.model_files import FORMAT, gaussian_sampler, load_mlp_policy, squashed_gaussian_sampler
    from agents.policies.registry import resolve_policy
    from agents.policies.shield import ShieldConfig, ShieldedPolicy
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    folder = config_path.parent
    config = json.loads(config_path.read_text())
    assert config["format"] == FORMAT == "redundant-avoid/mlp-v1"
    env_id = config.get("env_id", "RedundantAvoid-v0")
    assert env_id in LEVELS, f"{folder.name}: env_id {env_id!r} is not a registered level"
    assert (folder / "weights.safetensors").is_file()

    def refuse(*args, **kwargs):
        raise AssertionError(f"{folder.name} was unpickled")

    with monkeypatch.context() as patch:  # loading must not unpickle anything
        for name in ("load", "loads", "Unpickler"):
            patch.setattr(pickle, name, refuse)
        if "torch" in sys.modules:
            patch.setattr(sys.modules["torch"], "load", refuse)
        mlp = load_mlp_policy(folder)
        policy = resolve_policy(str(folder))
    assert policy.kind == "model"
    # The level's episodes, with the env arguments the model was trained with (its observation).
    level = LEVELS[env_id]
    venv = RedundantAvoidVectorEnv(num_envs=3, max_episode_steps=level.max_episode_steps,
                                   **{**level.kwargs, **policy.env_kwargs})
    try:
        predict = policy.build(venv)
        # What the resolver must compose: the network, sampled if the file says so (seed 0, the resolver's
        # default), under the shield if it was trained through it.
        expected: Any = mlp
        if config.get("deterministic") is False:
            expected = (squashed_gaussian_sampler(mlp, 0) if mlp.log_std_weight is not None  # a SAC actor
                        else gaussian_sampler(mlp, mlp.action_std, 0))
        wrapper = config.get("env_wrapper") or {}
        n_actions = int(venv.single_action_space.shape[0])
        for name, settings in wrapper.items():  # in the file's order, as the resolver wraps
            if name == "shield":
                expected = ShieldedPolicy(venv, expected, ShieldConfig.from_dict(settings))
            elif name == "route":  # the route network's command, times its gain, is the shield's proposal
                gain, shield = settings["gain"], ShieldConfig.from_dict(settings["shield"])
                network = expected
                expected = ShieldedPolicy(venv, lambda o, net=network, g=gain: np.clip(g * net(o), -1, 1), shield)
            elif name == "route_choice":  # the network scores route options; the controller drives the best
                from agents.policies.route_choice import RouteChoicePolicy, ViaPoints
                from agents.policies.route_filter import FilteredRouteChoicePolicy

                options = ViaPoints.from_dict(settings)  # with filter_top_k: checked at each episode's start
                expected = (FilteredRouteChoicePolicy if options.filter_top_k else RouteChoicePolicy)(
                    venv, expected, options)
        if "route_choice" not in wrapper:
            assert mlp.action_dim == n_actions
        observation, _ = venv.reset(seed=0)
        if "route_choice" not in wrapper:
            assert observation.shape == (3, mlp.observation_dim)
        for _ in range(5):
            action = np.asarray(predict(observation))
            assert action.shape == (3, n_actions) and np.all(np.isfinite(action))
            assert np.all(np.abs(action) <= 1.0)
            np.testing.assert_allclose(action, expected(observation), atol=1e-6)
            observation, reward, _, _, _ = venv.step(action)
            assert np.all(np.isfinite(reward))
    finally:
        venv.close()


@pytest.mark.parametrize("env_id", LEVEL_IDS)
def test_each_level_trains_a_few_thousand_steps(env_id: str) -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from agents.training.sb3 import DEFAULT_HYPERPARAMS, load_hyperparams, make_train_env, resolve_hyperparams

    # The level's own entry of the hyperparameter file (the zoo's: one per env id), tiny rollouts.
    key, raw = load_hyperparams(DEFAULT_HYPERPARAMS, env_id, None, ["n_steps=256", "batch_size=256", "n_epochs=1"])
    assert key == env_id
    hp = resolve_hyperparams(raw)
    level = LEVELS[env_id]
    env_kwargs = {"action_mode": "joint_velocity", **hp["env_kwargs"], **level.kwargs,
                  "max_episode_steps": level.max_episode_steps}
    venv = make_train_env(env_kwargs, n_envs=4, seed=0, normalize=hp["normalize"])
    try:
        assert venv.get_attr("config")[0].scenario == level.kwargs.get("scenario", "random")
        model = PPO(hp["policy"], venv, seed=0, device="cpu", verbose=0, **hp["algo_kwargs"])
        model.learn(total_timesteps=2048)
        assert model.num_timesteps >= 2048
        observation = venv.reset()
        action, _ = model.predict(observation, deterministic=True)
        assert action.shape == (4, 6) and np.all(np.isfinite(action))
    finally:
        venv.close()
