"""Smoke tests of PPO training (scripts/train_ppo.py, agents.training.sb3, agents.training.callbacks): a few hundred
steps in
both action modes, the saved files, loading a policy back, and resuming from a checkpoint. ~20 s on 2 cores."""

from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

from agents.training.sb3 import (  # noqa: E402
    apply_overrides,
    load_hyperparams,
    load_policy,
    make_eval_env,
    parse_normalize,
    parse_policy_kwargs,
    parse_schedule,
    resolve_hyperparams,
)

REPO = Path(__file__).resolve().parents[3]
SCRIPT = REPO / "scripts" / "train_ppo.py"
SMALL = ["--n-envs", "4", "--hp", "n_steps=64", "--hp", "batch_size=128", "--eval-freq", "256", "--eval-episodes",
         "4", "--checkpoint-freq", "256", "--no-progress-bar", "--verbose", "0", "--seed", "3"]


RESIDUAL_OPTIONS = ["--hp", "env_kwargs.link_features=true", "--hp", "env_kwargs.residual_gate=look_ahead",
                    "--hp", "env_kwargs.proximity_penalty=1.0", "--hp", "env_kwargs.obstacle_speed_range=[0.05,0.3]",
                    "--eval-env", "obstacle_speed_range=[0.05,0.2]"]


def _train_ppo_module():
    spec = importlib.util.spec_from_file_location("train_ppo", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


train_ppo = _train_ppo_module()


def read_curve(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One 512-step run per action mode; the residual one with the options of the shipped residual model."""
    root = tmp_path_factory.mktemp("runs")
    result = {}
    for mode in ("residual", "joint_velocity"):
        out = root / mode
        extra = RESIDUAL_OPTIONS if mode == "residual" else []
        train_ppo.main(["--action-mode", mode, "--total-timesteps", "512", "--out", str(out), *SMALL, *extra])
        result[mode] = out
    return result


@pytest.mark.parametrize("mode", ["residual", "joint_velocity"])
def test_training_writes_a_loadable_run(runs: dict[str, Path], mode: str) -> None:
    out = runs[mode]
    for name in ("model.zip", "vecnormalize.pkl", "config.json", "weights.safetensors", "learning_curve.csv",
                 "learning_curve.png", "evaluations.npz", "best/best_model.zip", "best/vecnormalize.pkl",
                 "best/config.json", "best/weights.safetensors",
                 "checkpoints/rl_model_256_steps.zip", "checkpoints/rl_model_vecnormalize_256_steps.pkl"):
        assert (out / name).is_file(), name
    assert any((out / "tb").rglob("events.out.tfevents.*"))

    config = json.loads((out / "config.json").read_text())
    assert config["status"] == "finished"
    assert config["action_mode"] == mode and config["env_kwargs"]["action_mode"] == mode
    assert config["total_timesteps"] == 512 and config["seed"] == 3
    assert config["hyperparams"]["n_steps"] == 64 and config["hyperparams"]["batch_size"] == 128
    assert {"stable_baselines3", "torch", "numpy"} <= set(config["versions"])
    assert config["wall_time_s"] > 0
    if mode == "residual":  # trained on faster obstacles than it is evaluated on
        assert config["env_kwargs"]["obstacle_speed_range"] == [0.05, 0.3]
        assert config["eval"]["env_kwargs"]["obstacle_speed_range"] == [0.05, 0.2]
        assert config["env_kwargs"]["link_features"] is True

    rows = read_curve(out / "learning_curve.csv")
    assert [int(r["timesteps"]) for r in rows] == [0, 256, 512]  # evaluation before the first update, then every 256
    for row in rows:
        assert 0.0 <= float(row["success_rate"]) <= 1.0 and 0.0 <= float(row["collision_rate"]) <= 1.0
        assert int(row["n_episodes"]) == 4 and np.isfinite(float(row["mean_reward"]))

    with pytest.raises(ValueError, match="trust_pickle"):  # SB3's files are pickles: only with consent
        load_policy(out / "model.zip")
    model, vecnormalize, loaded_config = load_policy(out / "model.zip", trust_pickle=True)
    assert vecnormalize is not None and not vecnormalize.training
    assert loaded_config["action_mode"] == mode
    env = make_eval_env(loaded_config["env_kwargs"], n_envs=3, seed=0)
    obs = env.reset()
    action, _ = model.predict(vecnormalize.normalize_obs(obs), deterministic=True)
    assert action.shape == (3, *env.action_space.shape) == (3, 6)
    assert np.all(action >= env.action_space.low) and np.all(action <= env.action_space.high)
    single, _ = model.predict(vecnormalize.normalize_obs(obs[0]), deterministic=True)
    assert single.shape == (6,) and env.action_space.contains(single.astype(np.float32))
    env.close()

    # The run folder (and best/) is a pickle-free mlp-v1 policy with the same actions as SB3's loader.
    from agents.policies.model_files import FORMAT
    from agents.policies.registry import resolve_policy
    from agents.policies.run_folder import RunFolder

    assert RunFolder(out).is_policy() and RunFolder(out / "best").is_policy()
    assert loaded_config["format"] == FORMAT and loaded_config["status"] == "finished"
    for path in (out, out / "model.zip"):  # model.zip resolves to its pickle-free twin
        policy = resolve_policy(str(path))
        assert policy.kind == "model" and policy.source == str(out)
        np.testing.assert_allclose(policy.predict(obs), action, atol=1e-5)
        assert policy.env_kwargs["action_mode"] == mode


def test_residual_policy_starts_near_zero() -> None:
    """With the YAML's residual entry a fresh policy's mean action is ~0 (SB3 initializes the action net with
    gain 0.01), so the agent starts as the analytic controller; its exploration std is exp(log_std_init)."""
    from stable_baselines3 import PPO

    from agents.training.sb3 import make_train_env

    _, raw = load_hyperparams(action_mode="residual", overrides=["n_steps=8", "batch_size=32"])
    hp = resolve_hyperparams(raw)
    env = make_train_env({"action_mode": "residual", **hp["env_kwargs"]}, 4, 0, hp["normalize"])
    model = PPO(hp["policy"], env, seed=0, device="cpu", **hp["algo_kwargs"])
    obs = env.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert np.abs(action).max() < 0.05
    std = float(np.exp(hp["algo_kwargs"]["policy_kwargs"]["log_std_init"]))
    assert std < 0.15
    env.close()


def test_resume_continues_timesteps_and_logs(runs: dict[str, Path]) -> None:
    out = runs["residual"]
    checkpoint = out / "checkpoints" / "rl_model_256_steps.zip"
    config = train_ppo.main(["--total-timesteps", "768", "--out", str(out), "--resume", str(checkpoint), *SMALL])
    assert config["action_mode"] == "residual"  # taken from the checkpoint's config.json
    assert config["total_timesteps"] == 768 and config["resumed_from"] == str(checkpoint)
    assert [s["start_timesteps"] for s in config["segments"]] == [256]  # the later first-run segment is dropped
    rows = read_curve(out / "learning_curve.csv")
    assert [int(r["timesteps"]) for r in rows] == [0, 256, 512, 768]
    model, _, _ = load_policy(out, trust_pickle=True)
    assert model.num_timesteps == 768
    from agents.policies.model_files import load_mlp_policy

    assert load_mlp_policy(out).config["total_timesteps"] == 768  # the exported policy is the resumed one
    assert len(list((out / "tb").iterdir())) == 1  # the same TensorBoard run continues
    assert (out / "checkpoints" / "rl_model_768_steps.zip").is_file()


@pytest.mark.parametrize("item", ["link_features=false", "residual_gate=none", "scenario=free", "no_equals_sign"])
def test_eval_env_cannot_change_what_the_policy_depends_on(tmp_path: Path, item: str) -> None:
    with pytest.raises(SystemExit):
        train_ppo.main(["--action-mode", "residual", "--total-timesteps", "512", "--out", str(tmp_path / "run"),
                        *SMALL, "--eval-env", item])
    assert not (tmp_path / "run" / "model.zip").exists()


def test_refuses_to_overwrite_a_run(runs: dict[str, Path]) -> None:
    with pytest.raises(SystemExit):
        train_ppo.main(["--action-mode", "joint_velocity", "--total-timesteps", "256", "--out",
                        str(runs["joint_velocity"]), *SMALL])


def test_plot_from_the_command_line(runs: dict[str, Path]) -> None:
    target = runs["joint_velocity"] / "learning_curve.png"
    target.unlink()
    subprocess.run([sys.executable, str(SCRIPT), "--plot", str(runs["joint_velocity"])], check=True,
                   capture_output=True, timeout=120)
    assert target.is_file() and target.stat().st_size > 1000


def test_hyperparameter_parsing() -> None:
    key, raw = load_hyperparams(action_mode="residual", overrides=["n_steps=64", "env_kwargs.n_obstacles=3",
                                                                   "learning_rate=1e-3"])
    assert key == "RedundantAvoid-v0-residual"
    hp = resolve_hyperparams(raw)
    assert hp["algo_kwargs"]["n_steps"] == 64 and hp["algo_kwargs"]["learning_rate"] == pytest.approx(1e-3)
    assert hp["env_kwargs"] == {"residual_scale": 0.5, "n_obstacles": 3}
    assert hp["normalize"] == {"norm_obs": True, "norm_reward": False, "gamma": hp["algo_kwargs"]["gamma"]}
    assert hp["algo_kwargs"]["policy_kwargs"]["log_std_init"] <= -2

    schedule = parse_schedule("learning_rate", "lin_3e-4")
    assert schedule(1.0) == pytest.approx(3e-4) and schedule(0.5) == pytest.approx(1.5e-4) and schedule(0.0) == 0
    assert parse_schedule("clip_range", "0.2") == pytest.approx(0.2)
    import torch

    kwargs = parse_policy_kwargs("dict(activation_fn=nn.ReLU, net_arch=dict(pi=[8], vf=[8]))")
    assert kwargs == {"activation_fn": torch.nn.ReLU, "net_arch": {"pi": [8], "vf": [8]}}
    assert parse_normalize(False) is None and parse_normalize(True, 0.9) == {"gamma": 0.9}
    assert apply_overrides({"a": 1}, ["b.c=x"]) == {"a": 1, "b": {"c": "x"}}
    with pytest.raises(ValueError, match="unknown hyperparameters"):
        resolve_hyperparams({**raw, "n_step": 3})
    with pytest.raises(ValueError, match="no entry"):
        load_hyperparams(key="CartPole-v1")
