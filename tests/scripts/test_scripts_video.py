"""Tests of ``scripts/record_video.py`` and ``scripts/demo.py``: they run headless and write playable files; every
policy of the one resolver records (look_ahead_filter included, which the old script's own resolver rejected)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = REPO_ROOT / "scripts"
SCENARIOS = ("free", "arm_blocked", "on_path", "moving", "moving_crossing", "failure")


def run_script(name: str, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    # This checkout's packages, whatever is installed in the interpreter.
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return subprocess.run([sys.executable, str(SCRIPTS / name), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


def test_record_video_writes_mp4_and_gif(tmp_path: Path) -> None:
    out = tmp_path / "videos"
    proc = run_script("record_video.py", "--scenario", "free", "--policy", "baseline", "--out", str(out),
                      "--seed", "0", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    mp4, gif = out / "free_baseline_ep0.mp4", out / "free_baseline_ep0.gif"
    assert mp4.stat().st_size > 1000
    assert gif.stat().st_size > 1000
    frames = iio.imread(gif, index=None)
    assert frames.ndim == 4 and frames.shape[0] > 1 and frames.shape[1:3] == (300, 300)
    assert "steps=" in proc.stdout and "success=True" in proc.stdout and str(mp4) in proc.stdout


def test_record_video_rejects_a_bad_policy(tmp_path: Path) -> None:
    proc = run_script("record_video.py", "--policy", "nonsense", "--out", str(tmp_path), cwd=tmp_path)
    assert proc.returncode == 2
    assert "baseline" in proc.stderr and "random" in proc.stderr


def test_demo_prints_every_scenario(tmp_path: Path) -> None:
    proc = run_script("demo.py", "--out", str(tmp_path / "v"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    table = [line for line in proc.stdout.splitlines() if line.startswith("|")]
    assert table[0].startswith("| scenario |")
    listed = {line.split("|")[1].strip() for line in table[2:]}
    assert listed == set(SCENARIOS)
    assert (tmp_path / "v" / "moving_crossing_baseline_ep0.mp4").stat().st_size > 0
    assert (tmp_path / "v" / "moving_crossing_baseline_ep0.gif").stat().st_size > 0


def test_record_video_runs_a_saved_sb3_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # An untrained PPO saved the way a training script would: model.zip, vecnormalize.pkl and config.json (residual
    # mode, whose observation is 6 entries longer: a mode mismatch would fail on the observation shape).
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import redundant_avoid_env  # noqa: F401

    run = tmp_path / "run"
    run.mkdir()
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("RedundantAvoid-v0", action_mode="residual")]))
    PPO("MlpPolicy", venv, n_steps=64, batch_size=32, device="cpu").save(run / "model.zip")
    venv.save(str(run / "vecnormalize.pkl"))
    (run / "config.json").write_text(json.dumps({"action_mode": "residual", "total_timesteps": 0}))

    from agents.cli import record_video_main

    # SB3's files are pickles: refused without consent, before anything runs.
    code = record_video_main(["--scenario", "moving", "--policy", str(run / "model.zip"), "--out", str(tmp_path / "v"),
                              "--max-steps", "5", "--no-mp4"])
    assert code == 2
    assert "--trust-pickle" in capsys.readouterr().err
    code = record_video_main(["--scenario", "moving", "--policy", str(run / "model.zip"), "--out", str(tmp_path / "v"),
                              "--max-steps", "5", "--no-mp4", "--trust-pickle"])
    assert code == 0
    assert "steps=5" in capsys.readouterr().out
    assert len(iio.imread(tmp_path / "v" / "moving_run_ep0.gif", index=None)) > 1

    # Without the config file, the default joint_velocity mode does not fit the model: a clear error.
    (run / "config.json").unlink()
    code = record_video_main(["--scenario", "moving", "--policy", str(run / "model.zip"), "--out",
                              str(tmp_path / "v"), "--max-steps", "5", "--no-mp4", "--trust-pickle"])
    assert code == 2
    assert "--action-mode the model was trained with" in capsys.readouterr().err


def test_record_video_takes_every_registered_policy(tmp_path: Path) -> None:
    from agents.cli import record_video_main

    code = record_video_main(["--scenario", "moving", "--policy", "look_ahead_filter", "--out", str(tmp_path),
                              "--max-steps", "4", "--no-mp4", "--gif-size", "64"])
    assert code == 0
    assert (tmp_path / "moving_look_ahead_filter_ep0.gif").stat().st_size > 0


def test_record_video_runs_a_level_with_a_shielded_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from agents.cli import record_video_main

    model = Path(__file__).resolve().parents[2] / "models" / "level1_direct_shield"
    code = record_video_main(["--scenario", "RedundantAvoidLevel1-v0", "--policy", str(model), "--out",
                              str(tmp_path / "v"), "--max-steps", "6", "--no-mp4", "--seed", "3"])
    assert code == 0
    out = capsys.readouterr().out
    assert "RedundantAvoidLevel1-v0 ep0 seed=3: steps=6" in out  # the level's episode, cut at --max-steps
    assert len(list((tmp_path / "v").glob("*.gif"))) == 1
    with pytest.raises(SystemExit):
        record_video_main(["--scenario", "RedundantAvoidLevel9-v0", "--out", str(tmp_path / "w")])
