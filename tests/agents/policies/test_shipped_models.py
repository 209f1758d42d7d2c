"""The trained models shipped in models/ load pickle-free and run (the heavy training stays out of CI).

models/ holds no pickle: each folder is a ``redundant-avoid/mlp-v1`` policy (config.json + weights.safetensors),
converted once from the SB3 ``model.zip`` + ``vecnormalize.pkl`` with trusted loading. ``tests/data/
shipped_model_actions.npz`` holds the actions SB3's loader gave on a batch of observations then: the converted
files must give the same ones.
"""

from __future__ import annotations

import contextlib
import json
import pickle
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.harness import run_episodes
from agents.policies.model_files import load_mlp_policy
from agents.policies.registry import resolve_policy

ROOT = Path(__file__).resolve().parents[3]
MODELS = ROOT / "models"
GOLDEN = ROOT / "tests" / "data" / "shipped_model_actions.npz"
SHIPPED = ("residual_ppo", "residual_ppo_scratch", "residual_ppo_lambda", "residual_ppo_ungated", "direct_ppo")
#: Policies learned from the planner for levels 1 and 2 (tests/agents/policies/test_level_models.py runs them on
#: their level).
LEVEL_MODELS = ("level1_residual_bc", "level1_direct_bc", "level2_residual_bc", "level2_direct_bc",
                "level1_residual_shield", "level2_residual_shield", "level1_direct_shield",
                "level2_direct_shield", "level1_route_distilled", "level1_route_choice", "level1_route_choice_shielded",
                "level1_route_choice_small", "level1_route_choice_small_shielded", "level1_route_choice_filtered",
                "level3_direct_shield",
                "level3_route_choice", "level3_route_choice_shielded")
#: Direct learning, no controller in the loop (end-effector modes; tests/agents/training/test_direct_recipes.py runs
#: every shipped model, these included).
DIRECT_MODELS = ("level0_ee_ppo", "level0_ee_sac", "level0_ee_ns_sac", "level0_ee_ns_sac_margin",
                 "level0_ee_ns_tqc", "level0_ee_ns_tqc_p30")


@contextlib.contextmanager
def no_unpickling() -> Iterator[None]:
    """Any unpickling (pickle, or torch.load) inside fails the test. (Only around loading: numba's own cache
    of compiled kernels is read with pickle when the env runs.)"""
    def refuse(*args, **kwargs):
        raise AssertionError("a shipped model was unpickled")

    with pytest.MonkeyPatch.context() as patch:
        for name in ("load", "loads", "Unpickler"):
            patch.setattr(pickle, name, refuse)
        torch = sys.modules.get("torch")
        if torch is not None:
            patch.setattr(torch, "load", refuse)
        yield


def test_models_hold_no_pickle() -> None:
    suffixes = {p.suffix for p in MODELS.rglob("*") if p.is_file()}
    assert not suffixes & {".pkl", ".zip", ".pt", ".pth", ".pickle"}, suffixes
    assert sorted(p.name for p in MODELS.iterdir() if p.is_dir()) == sorted(SHIPPED + LEVEL_MODELS + DIRECT_MODELS)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_gives_the_actions_of_the_sb3_original(name: str) -> None:
    golden = np.load(GOLDEN)
    with no_unpickling():
        policy = load_mlp_policy(MODELS / name)
    np.testing.assert_allclose(policy(golden[f"{name}/observations"]), golden[f"{name}/actions"], atol=2e-6)


@pytest.mark.parametrize("name, action_mode", [("residual_ppo", "residual"), ("residual_ppo_scratch", "residual"),
                                               ("residual_ppo_lambda", "residual"), ("direct_ppo", "joint_velocity")])
def test_shipped_model_loads_and_runs(name: str, action_mode: str) -> None:
    with no_unpickling():
        policy = resolve_policy(str(MODELS / name))
    assert policy.env_kwargs["action_mode"] == action_mode
    run = run_episodes(policy, n_episodes=6, seed=11, env_kwargs={**policy.env_kwargs, "scenario": "random"}, n_envs=3)
    results = run.results
    assert results.episodes == 6
    assert np.all(np.isfinite(results.path_length))
    if name.startswith("residual_ppo"):
        # It starts from the controller and stays close to it: it reaches most goals without collision.
        assert results.success.sum() >= 4


def test_shipped_residual_model_renders_a_named_scenario(tmp_path: Path) -> None:
    script = ROOT / "scripts" / "record_video.py"
    done = subprocess.run(
        [sys.executable, str(script), "--scenario", "free", "--policy", str(MODELS / "residual_ppo"),
         "--out", str(tmp_path), "--no-mp4"],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert list(tmp_path.glob("*.gif"))


@pytest.mark.parametrize("name, algo", [("level0_ee_sac", "SAC"), ("level0_ee_ns_sac", "SAC"),
                                        ("level0_ee_ns_sac_margin", "SAC"), ("level0_ee_ns_tqc", "TQC"),
                                        ("level0_ee_ns_tqc_p30", "TQC")])
def test_shipped_off_policy_direct_models_deploy_sampled_and_reach_the_goals(name: str, algo: str) -> None:
    """The direct level-0 learners (nothing in the loop) deploy as trained, sampling their squashed Gaussian, and
    reach most seeded validation goals (their held-out figures are 95.65-98.40 %)."""
    config = json.loads((MODELS / name / "config.json").read_text())
    assert config["algo"] == algo and config["deterministic"] is False and config["log_std_head"] is True
    with no_unpickling():
        policy = resolve_policy(str(MODELS / name), seed=5000)
    run = run_episodes(policy, n_episodes=100, seed=5000, env_kwargs=dict(policy.env_kwargs), n_envs=50)
    assert run.results.success.mean() >= 0.9 and run.results.collided.mean() <= 0.08
