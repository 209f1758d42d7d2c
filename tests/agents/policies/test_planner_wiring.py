"""The planner and the trap protocol through the library API and the command line (evaluate, --certify)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from agents.evaluation.harness import evaluate
from agents.policies.planner import ENV_KWARGS
from agents.policies.registry import FULL_AUTHORITY_ENV_KWARGS, registered_policies, resolve_policy

ROOT = Path(__file__).resolve().parents[3]


def test_planner_is_registered_with_its_env_arguments() -> None:
    assert "planner" in registered_policies()
    assert FULL_AUTHORITY_ENV_KWARGS is ENV_KWARGS
    assert resolve_policy("planner").env_kwargs["residual_scale"] == ENV_KWARGS["residual_scale"]


def test_trap_scenario_runs_on_the_env_engine_and_certifies() -> None:
    report = evaluate("planner", episodes=6, seed=3, scenario="trap", n_envs=3, certify=True)
    record = report.record
    assert record["config"]["engine"] == "env" and record["episodes"] == 6
    assert record["config"]["sampling"]["scenario"] == "trap"
    certified = record["certified"]
    assert certified["episodes"] == 6 and 0 <= certified["certified"] <= 6
    assert "certified solvable" in report.to_markdown()
    baseline = evaluate("baseline", episodes=6, seed=3, scenario="trap", n_envs=3).record
    assert baseline["config"]["engine"] == "env"


def test_trap_moving_and_bad_combinations() -> None:
    record = evaluate("baseline", episodes=4, seed=0, scenario="trap", moving=True, n_envs=2).record
    assert record["config"]["sampling"]["scenario"] == "trap_moving"
    with pytest.raises(ValueError, match="certify"):
        evaluate("baseline", episodes=4, scenario="free", certify=True)
    with pytest.raises(ValueError, match="engine rollout"):
        evaluate("baseline", episodes=4, scenario="trap", engine="rollout")


def test_evaluate_script_takes_scenario_trap_and_certify(tmp_path: Path) -> None:
    out = tmp_path / "trap.json"
    subprocess.run([sys.executable, str(ROOT / "scripts" / "evaluate.py"), "--policy", "baseline", "--scenario", "trap",
                    "--episodes", "4", "--n-envs", "2", "--certify", "--json", str(out)], check=True, cwd=ROOT,
                   capture_output=True, text=True, timeout=300)
    record = json.loads(out.read_text())
    assert record["certified"]["episodes"] == 4 and record["config"]["protocol"] == "trap (strict metric)"
