"""A non-editable wheel works outside the checkout: built here, installed into a fresh venv (reusing this
environment's installed dependencies, so nothing is downloaded), then an env step, ``load_hyperparams()``
(package data), an evaluation of a shipped model and the ``redundant-avoid`` console script run there.
The wheel is built after ``python -m redundant_avoid_env.warm`` (as ``bash scripts/setup.sh wheel`` does), so it
ships the numba cache: the first make + reset + step in the fresh venv (another folder, other mtimes) compiles
nothing. ~30-60 s (~2 min more when the checkout's own cache is stale: the warm-up then compiles)."""

from __future__ import annotations

import json
import shutil
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.wheel

CHECK = r'''
import sys, json
from pathlib import Path
import gymnasium as gym
import numpy as np
import redundant_avoid_env, agents
from agents.training.sb3 import load_hyperparams
from agents.evaluation.harness import evaluate
here = Path(sys.argv[1]).resolve()
for module in (redundant_avoid_env, agents):
    assert Path(module.__file__).resolve().is_relative_to(here / "venv"), module.__file__
env = gym.make("RedundantAvoid-v0")
obs, _ = env.reset(seed=0)
obs, reward, *_ = env.step(env.action_space.sample())
assert np.all(np.isfinite(obs)) and np.isfinite(reward)
from redundant_avoid_env import kernels
stats = kernels.task_rows.stats  # the shipped cache was used: loaded, not compiled
assert sum(stats.cache_hits.values()) >= 1 and not sum(stats.cache_misses.values()), stats
assert Path(stats.cache_path).resolve().is_relative_to(here / "venv"), stats.cache_path
key, entry = load_hyperparams(action_mode="residual")
report = evaluate(str(here / "residual_ppo"), episodes=4, seed=0, protocol="strict", n_envs=2)
print(json.dumps({"key": key, "n_steps": entry["n_steps"], "episodes": report.record["episodes"],
                  "policy": report.record["config"]["policy_name"]}))
'''


def test_wheel_installs_and_runs_outside_the_checkout(tmp_path: Path) -> None:
    # Build from a copy of the sources, so the checkout gets no build/ or .egg-info.
    source = tmp_path / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    for package in ("agents", "redundant_avoid_env"):
        # The checkout's numba cache comes along (valid in another folder: its stamps are content hashes); the
        # warm-up below loads what is fresh and compiles the rest into the copy.
        shutil.copytree(ROOT / package, source / package, ignore=shutil.ignore_patterns("__pycache__"))
    warm = subprocess.run([sys.executable, "-m", "redundant_avoid_env.warm", "--json"], cwd=source,
                          capture_output=True, text=True, timeout=900)
    assert warm.returncode == 0, warm.stderr[-3000:]
    warmed = json.loads(warm.stdout)["functions"]
    assert {Path(f["cache_path"]).resolve() for f in warmed if f["signatures"]} == {
        (source / "redundant_avoid_env" / "_numba_cache").resolve(),
        (source / "redundant_avoid_env" / "_numba_cache" / "kernels").resolve(),
        (source / "redundant_avoid_env" / "_numba_cache" / "planning").resolve()}  # the subpackages' own folders
    wheels = tmp_path / "wheels"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels), str(source)], check=True,
                   capture_output=True, timeout=300)
    (wheel,) = wheels.glob("redundant_avoid-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        shipped = archive.namelist()
    assert any(name.startswith("redundant_avoid_env/_numba_cache/kernels/task.task_rows-") for name in shipped)
    assert "redundant_avoid_env/_numba_cache/manifest.json" in shipped

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    subprocess.run([*pip, "--python", str(python), "install", "--no-deps", "--no-index", str(wheel)], check=True,
                   capture_output=True, timeout=300)
    # Reuse this environment's dependencies (numpy, gymnasium, numba, safetensors, ...): a path entry after the
    # venv's own site-packages, so the installed wheel, not this checkout, is what gets imported.
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             check=True, capture_output=True, text=True).stdout.strip()
    deps = [p for p in site.getsitepackages() if Path(p).is_dir()] or [sysconfig.get_paths()["purelib"]]
    (Path(purelib) / "reuse_deps.pth").write_text("\n".join(deps) + "\n")

    shutil.copytree(ROOT / "models" / "residual_ppo", tmp_path / "residual_ppo")
    (tmp_path / "check.py").write_text(CHECK)
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path)}
    done = subprocess.run([str(python), "check.py", str(tmp_path)], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert '"key": "RedundantAvoid-v0-residual"' in done.stdout and '"episodes": 4' in done.stdout
    assert '"policy": "residual_ppo"' in done.stdout
    help_text = subprocess.run([str(venv / "bin" / "redundant-avoid"), "--help"], cwd=tmp_path, env=env,
                               capture_output=True, text=True, timeout=120)
    assert help_text.returncode == 0 and "record-video" in help_text.stdout
