"""Warm start by behaviour cloning (:mod:`agents.training.imitation`, ``train_ppo.py --imitate``): the cloned policy is
closer to the teacher than the untrained one, the value head fits the returns, and bad requests are refused."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from agents.policies.look_ahead_filter import ENV_KWARGS, LookAheadFilterPolicy
from agents.training.imitation import _discounted_returns, imitate
from agents.training.sb3 import make_train_env

REPO = Path(__file__).resolve().parents[3]
ENV = {**ENV_KWARGS, "scenario": "random", "obstacle_speed_range": (0.2, 0.5)}


def test_discounted_returns_stop_at_episode_ends() -> None:
    rewards = np.array([[1.0], [1.0], [1.0]])
    dones = np.array([[0.0], [1.0], [0.0]])
    np.testing.assert_allclose(_discounted_returns(rewards, dones, 0.5)[:, 0], [1.5, 1.0, 1.0])


def test_cloned_policy_fits_the_teacher_on_its_states() -> None:
    """The regression works: on the states it was fitted on, the clone's mean action is far closer to the
    teacher's than the untrained (near-zero) policy. (It generalizes only with many more teacher states than a
    test can afford: tens of thousands of acting states, see models/README.md.)"""
    env = make_train_env(ENV, n_envs=8, seed=0, normalize={"norm_obs": True, "norm_reward": False})
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu",
                policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}})
    before = model.policy.state_dict()["action_net.weight"].clone()
    stats = imitate(model, env, LookAheadFilterPolicy(), n_steps=16_000, epochs=60, seed=0)
    assert stats["acting_states"] > 50 and stats["teacher_steps"] == 16_000
    assert stats["action_mse"] < 0.3 * stats["zero_action_mse"]
    assert not th.equal(before, model.policy.state_dict()["action_net.weight"])
    # The exploration noise is left as configured.
    assert th.allclose(model.policy.log_std, th.zeros_like(model.policy.log_std))


def test_too_few_steps_are_refused() -> None:
    env = make_train_env(ENV, n_envs=4, seed=0)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, device="cpu")
    with pytest.raises(ValueError, match="n_steps must be >= the number of sub-envs"):
        imitate(model, env, LookAheadFilterPolicy(), n_steps=2)


def _train_ppo():
    spec = importlib.util.spec_from_file_location("train_ppo", REPO / "scripts" / "train_ppo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SMALL = ["--n-envs", "4", "--hp", "n_steps=64", "--hp", "batch_size=128", "--eval-freq", "0", "--checkpoint-freq",
         "0", "--no-progress-bar", "--verbose", "0", "--total-timesteps", "256"]


def test_train_ppo_imitate_records_the_warm_start(tmp_path: Path) -> None:
    config = _train_ppo().main(["--action-mode", "residual", "--out", str(tmp_path / "run"), *SMALL,
                                "--hp", "env_kwargs.link_features=true", "--hp", "env_kwargs.residual_gate=look_ahead",
                                "--imitate", "look_ahead_filter", "--imitate-steps", "2000", "--imitate-epochs", "2"])
    assert config["imitation"]["teacher"] == "look_ahead_filter"
    assert config["imitation"]["teacher_steps"] == 2000


def test_train_ppo_imitate_needs_the_filter_observation(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        _train_ppo().main(["--action-mode", "residual", "--out", str(tmp_path / "run"), *SMALL,
                           "--imitate", "look_ahead_filter"])
