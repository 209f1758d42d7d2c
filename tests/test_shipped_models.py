"""The trained models shipped in models/ load and run (the heavy training stays out of CI)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agents.evaluation import run_episodes
from agents.policies import resolve_policy

MODELS = Path(__file__).resolve().parents[1] / "models"


@pytest.mark.parametrize("name, action_mode", [("residual_ppo", "residual"), ("residual_ppo_scratch", "residual"),
                                               ("residual_ppo_lambda", "residual"), ("direct_ppo", "joint_velocity")])
def test_shipped_model_loads_and_runs(name: str, action_mode: str) -> None:
    policy = resolve_policy(str(MODELS / name))
    assert policy.env_kwargs["action_mode"] == action_mode
    run = run_episodes(policy.predict, n_episodes=6, seed=11, env_kwargs={**policy.env_kwargs, "scenario": "random"},
                       n_envs=3)
    results = run.results
    assert results.episodes == 6
    assert np.all(np.isfinite(results.path_length))
    if name.startswith("residual_ppo"):
        # It starts from the controller and stays close to it: it reaches most goals without collision.
        assert results.success.sum() >= 4


def test_shipped_residual_model_renders_a_named_scenario(tmp_path: Path) -> None:
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "scripts" / "record_video.py"
    done = subprocess.run(
        [sys.executable, str(script), "--scenario", "free", "--policy", str(MODELS / "residual_ppo" / "model.zip"),
         "--out", str(tmp_path), "--no-mp4"],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert list(tmp_path.glob("*.gif"))
