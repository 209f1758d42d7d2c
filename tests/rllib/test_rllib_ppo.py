"""RLlib PPO: one short iteration of scripts/train_rllib.py with a remote env runner, its metrics and checkpoint, and
the mlp-v1 export checked against RLlib's deterministic actions with a numpy forward written here from the format's
definition (COMMON: "redundant-avoid/mlp-v1"). Runs in .venv-rllib; skipped where Ray is not installed."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("ray.rllib")
safetensors_numpy = pytest.importorskip("safetensors.numpy")

import gymnasium as gym  # noqa: E402

import redundant_avoid_env  # noqa: E402,F401
from agents.training import rllib  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("rllib") / "run"
    cmd = [sys.executable, str(ROOT / "scripts" / "train_rllib.py"), "--iterations", "1", "--env-runners", "1",
           "--envs-per-runner", "2", "--train-batch-size", "400", "--minibatch-size", "200", "--epochs", "1",
           "--hidden", "16", "16", "--num-cpus", "2", "--out", "run"]  # relative, as a user types it
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=out.parent)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return out, proc.stdout


def reference_forward(policy: Path, observations: np.ndarray) -> np.ndarray:
    """The mlp-v1 policy, from its two files only."""
    config = json.loads((policy / "config.json").read_text())
    tensors = safetensors_numpy.load_file(str(policy / "weights.safetensors"))
    x = np.asarray(observations, dtype=np.float64)
    if config["observation_mean"] is not None:
        x = (x - np.asarray(config["observation_mean"])) / np.sqrt(np.asarray(config["observation_var"]) +
                                                                   config["epsilon"])
        if config["observation_clip"] is not None:
            x = np.clip(x, -config["observation_clip"], config["observation_clip"])
    n_layers = len(config["hidden_sizes"]) + 1
    for i in range(n_layers):
        x = x @ tensors[f"layers.{i}.weight"].astype(np.float64).T + tensors[f"layers.{i}.bias"]
        if i < n_layers - 1:
            x = np.tanh(x) if config["activation"] == "tanh" else np.maximum(x, 0.0)
    return np.clip(x, -1.0, 1.0)


def env_observations(n: int, **env_kwargs) -> np.ndarray:
    env = gym.make("RedundantAvoid-v0", **env_kwargs)
    obs, _ = env.reset(seed=7)
    out = []
    rng = np.random.default_rng(7)
    while len(out) < n:
        out.append(obs)
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return np.asarray(out, dtype=np.float32)


def test_one_iteration_logs_episode_metrics_and_checkpoints(run: tuple[Path, str]) -> None:
    out, stdout = run
    rows = [json.loads(line) for line in (out / "progress.jsonl").read_text().splitlines()]
    assert len(rows) == 1 and rows[0]["env_steps"] >= 400
    assert rows[0]["episodes"] >= 1  # 400 steps of the residual controller end several episodes
    for key in rllib.EPISODE_METRICS:
        assert math.isfinite(rows[0][key]), (key, rows[0])
        assert f"{key}=" in stdout
    assert 0.0 <= rows[0]["is_success"] <= 1.0 and 0.0 <= rows[0]["collided"] <= 1.0
    assert (out / "checkpoints" / "final" / "rllib_checkpoint.json").is_file()


def test_export_is_mlp_v1_and_reproduces_rllib_deterministic_actions(run: tuple[Path, str]) -> None:
    out, _ = run
    policy = out / "policy"
    assert sorted(p.name for p in policy.iterdir()) == ["config.json", "weights.safetensors"]
    config = json.loads((policy / "config.json").read_text())
    assert config["format"] == "redundant-avoid/mlp-v1" and config["trained_by"] == "rllib"
    assert config["env_id"] == "RedundantAvoid-v0" and config["env_kwargs"]["action_mode"] == "residual"
    assert config["hidden_sizes"] == [16, 16] and config["action_dim"] == 6
    obs = env_observations(300, action_mode="residual")
    assert config["observation_dim"] == obs.shape[1]
    # The learner's module from the checkpoint: the export (taken from the env runner) must hold the trained weights.
    module = rllib.load_module(out / "checkpoints" / "final")
    theirs = rllib.rllib_deterministic_actions(module, obs)
    ours = reference_forward(policy, obs)
    assert np.max(np.abs(ours - theirs)) < 1e-5
    assert np.std(theirs) > 1e-4  # not a degenerate all-zero policy that any export would match


def test_export_refuses_a_module_it_cannot_represent(run: tuple[Path, str], tmp_path: Path) -> None:
    import torch.nn as nn

    module = rllib.load_module(run[0] / "checkpoints" / "final")
    module.pi.net.mlp.append(nn.LayerNorm(12))
    with pytest.raises(ValueError, match="Linear layers and one activation"):
        rllib.export_mlp_v1(module, tmp_path / "policy")
    assert not (tmp_path / "policy").exists()


def test_log_episode_metrics_reads_the_last_info() -> None:
    logged = []
    logger = SimpleNamespace(log_value=lambda key, value, **kw: logged.append((key, value, kw["reduce"])))
    infos = [{"is_success": False}, {"is_success": True, "collided": False, "episode_min_clearance": 0.25}]
    episode = SimpleNamespace(get_infos=lambda i: infos[i])
    rllib.log_episode_metrics(episode=episode, metrics_logger=logger, env_index=0)
    assert logged == [("is_success", 1.0, "mean"), ("collided", 0.0, "mean"), ("episode_min_clearance", 0.25, "mean")]


def test_worker_env_id_imports_the_package() -> None:
    assert rllib.worker_env_id("RedundantAvoid-v0") == "redundant_avoid_env:RedundantAvoid-v0"
    assert rllib.worker_env_id("pkg:Other-v1") == "pkg:Other-v1"
    with pytest.raises(ValueError, match="minibatch_size"):
        rllib.ppo_config(train_batch_size=100, minibatch_size=200)
