"""A 2-trial Ray Tune sweep of the SB3 PPO hyperparameters (scripts/tune_ppo.py), tiny budgets: each trial reports a
success rate with its Wilson interval on the validation episodes. Runs in .venv-rllib; skipped without Ray Tune."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray.tune")
pytest.importorskip("stable_baselines3")

from agents.training.rllib import wilson_interval  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def test_two_trial_sweep_reports_success_rate_per_trial(tmp_path: Path) -> None:
    out = tmp_path / "trials.json"
    cmd = [sys.executable, str(ROOT / "scripts" / "tune_ppo.py"), "--trials", "2", "--timesteps", "256",
           "--eval-episodes", "16", "--hp", "n_envs=2", "--hp", "n_steps=64", "--hp", "batch_size=64",
           "--num-cpus", "2", "--storage-path", str(tmp_path / "tune"), "--json", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = json.loads(out.read_text())
    assert len(rows) == 2
    assert rows[0]["trial"] != rows[1]["trial"]
    assert rows[0]["hyperparams"] != rows[1]["hyperparams"]  # sampled, not one configuration twice
    for row in rows:
        assert row["eval_episodes"] == 16 and row["timesteps"] >= 256
        low, high = wilson_interval(round(row["success_rate"] * 16), 16)
        assert row["success_low"] == pytest.approx(low) and row["success_high"] == pytest.approx(high)
        assert row["success_low"] <= row["success_rate"] <= row["success_high"]
    assert "success (95 % Wilson)" in proc.stdout


def test_wilson_interval() -> None:
    # Reference values: Wilson score interval, z = 1.96 (e.g. statsmodels proportion_confint(method="wilson")).
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-4) and high == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 20)[0] == 0.0 and wilson_interval(20, 20)[1] == 1.0
