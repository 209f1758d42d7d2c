"""CI smoke test of the direct-learning recipe of level 0 (end_effector PPO, hyperparams/ppo.yml entry
``RedundantAvoid-v0-end_effector``): a few thousand steps train and give a loadable, pickle-free policy folder; and
every shipped model in models/ loads pickle-free and acts in its own env."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.evaluation.harness import run_episodes  # noqa: E402
from agents.policies.model_files import load_mlp_policy  # noqa: E402
from agents.policies.registry import resolve_policy  # noqa: E402
from agents.training.train import main as train_main  # noqa: E402
from redundant_avoid_env import LEVELS  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
MODELS = ROOT / "models"
SMALL = ["--n-envs", "8", "--hp", "n_steps=256", "--hp", "batch_size=512", "--eval-freq", "2048",
         "--eval-episodes", "8", "--eval-seed", "5000", "--checkpoint-freq", "0", "--no-progress-bar", "--verbose",
         "0", "--seed", "3"]


def test_end_effector_recipe_trains_and_deploys(tmp_path: Path) -> None:
    out = tmp_path / "ee"
    train_main(["--action-mode", "end_effector", "--total-timesteps", "4096", "--out", str(out), *SMALL])
    config = json.loads((out / "config.json").read_text())
    assert config["action_mode"] == "end_effector" and config["action_dim"] == 2
    assert config["total_timesteps"] >= 4096
    policy = resolve_policy(str(out))
    assert policy.env_kwargs["action_mode"] == "end_effector"
    run = run_episodes(policy, n_episodes=4, seed=5000, env_kwargs=dict(policy.env_kwargs), n_envs=4)
    assert run.results.episodes == 4 and np.all(np.isfinite(run.results.path_length))


def _shipped() -> list[str]:
    return sorted(p.name for p in MODELS.iterdir() if (p / "weights.safetensors").is_file())


@pytest.mark.parametrize("name", _shipped())
def test_every_shipped_model_loads_and_acts(name: str) -> None:
    mlp = load_mlp_policy(MODELS / name)
    policy = resolve_policy(str(MODELS / name))
    env_id = mlp.config.get("env_id") or "RedundantAvoid-v0"
    env_kwargs = {**LEVELS[env_id].kwargs, **policy.env_kwargs} if env_id in LEVELS else dict(policy.env_kwargs)
    run = run_episodes(policy, n_episodes=2, seed=7, env_kwargs=env_kwargs, n_envs=2)
    assert run.results.episodes == 2
    # The network's sizes: the env's observation and action, unless its env wrapper feeds it something else
    # (route_choice: goal-frame features in, one score per route option out).
    from agents.policies.env_wrappers import env_wrapper_of, network_shape
    from redundant_avoid_env.config import EnvConfig

    config = EnvConfig(**env_kwargs)
    expected = network_shape(env_wrapper_of(mlp.config), config, (config.observation_layout.size, config.action_dim))
    assert (mlp.observation_dim, mlp.action_dim) == expected
