"""End-to-end tests of ``scripts/evaluate.py`` and ``scripts/plot_distance.py``, run as subprocesses."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
EVALUATE = ROOT / "scripts" / "evaluate.py"
PLOT = ROOT / "scripts" / "plot_distance.py"
TABLE_KEYS = {"collision_and_not_reached", "collision_and_reached", "no_collision_and_not_reached", "success"}
TIMING_KEYS = ("wall_seconds", "total_seconds", "sampling_seconds")
NAMED = ("free", "arm_blocked", "on_path", "moving", "moving_crossing", "failure")


def run(script: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(script), *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


def evaluate(tmp_path: Path, *args: str) -> dict[str, Any]:
    out = tmp_path / f"out{len(list(tmp_path.iterdir()))}.json"
    proc = run(EVALUATE, *args, "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "| Success! |" in proc.stdout
    return json.loads(out.read_text())


def without_timing(record: dict[str, Any]) -> dict[str, Any]:
    record = dict(record)
    for key in TIMING_KEYS:
        record.pop(key, None)
    record["config"] = {k: v for k, v in record["config"].items() if k != "workers"}
    return record


def check_summary(record: dict[str, Any], episodes: int) -> None:
    for key in ("episodes", "success_rate", "collision_rate", "not_reached_rate", "table", "wall_seconds",
                "total_seconds", "config", "mean_min_clearance", "mean_steps_to_goal", "mean_path_length",
                "mean_smoothness"):
        assert key in record, key
    assert record["episodes"] == episodes
    table = record["table"]
    assert set(table) == TABLE_KEYS
    assert sum(table.values()) == episodes
    for key in ("success_rate", "collision_rate", "not_reached_rate"):
        assert 0.0 <= record[key] <= 1.0
    assert record["success_rate"] == pytest.approx(table["success"] / episodes)
    collided = table["collision_and_not_reached"] + table["collision_and_reached"]
    assert record["collision_rate"] == pytest.approx(collided / episodes)
    not_reached = table["collision_and_not_reached"] + table["no_collision_and_not_reached"]
    assert record["not_reached_rate"] == pytest.approx(not_reached / episodes)
    assert record["wall_seconds"] > 0 and record["total_seconds"] >= record["wall_seconds"]


@pytest.fixture(scope="module")
def report_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return evaluate(tmp_path_factory.mktemp("report"), "--scenario", "random", "--protocol", "report",
                    "--episodes", "50", "--seed", "3", "--controller", "report", "--alpha", "1.5")


def test_report_protocol(report_run: dict[str, Any]) -> None:
    check_summary(report_run, 50)
    assert report_run["config"]["controller_config"]["lambda_mode"] == "constant"
    assert report_run["config"]["alpha"] == 1.5
    # Table 1's random runs: collision within 1.0 of the centre, trigger at 1.2, i.e. a clearance of 0.2.
    assert report_run["config"]["controller_config"]["influence_distance"] == pytest.approx(0.2)
    assert report_run["report_table1"]["success"] == {"count": 4004, "percent": 80.08}
    assert "infeasible_share" not in report_run
    # Nothing is filtered out, but the strict criteria's verdict is counted against the same instances.
    from redundant_avoid_env.arm import PlanarArm
    from redundant_avoid_env.scenarios import (
        REPORT_COLLISION_DISTANCE,
        StrictSampling,
        is_feasible,
        sample_report_instances,
    )

    instances = sample_report_instances(np.random.default_rng(3), 50)
    expected = int((~is_feasible(PlanarArm(), instances, StrictSampling(radius=REPORT_COLLISION_DISTANCE))).sum())
    assert report_run["infeasible_instances"] == expected
    assert report_run["infeasible_instance_share"] == pytest.approx(expected / 50)


def test_same_seed_same_json_and_workers_do_not_matter(tmp_path: Path, report_run: dict[str, Any]) -> None:
    again = evaluate(tmp_path, "--scenario", "random", "--protocol", "report", "--episodes", "50", "--seed", "3",
                     "--controller", "report", "--alpha", "1.5", "--workers", "2")
    assert again["config"]["workers"] == 2
    assert without_timing(again) == without_timing(report_run)


def test_different_seed_differs(tmp_path: Path, report_run: dict[str, Any]) -> None:
    other = evaluate(tmp_path, "--scenario", "random", "--protocol", "report", "--episodes", "50", "--seed", "4",
                     "--controller", "report", "--alpha", "1.5")
    check_summary(other, 50)
    assert without_timing(other) != without_timing(report_run)


@pytest.mark.parametrize("moving", [False, True])
def test_strict_protocol(tmp_path: Path, moving: bool) -> None:
    extra = ["--moving"] if moving else []
    record = evaluate(tmp_path, "--scenario", "random", "--protocol", "strict", "--episodes", "50", "--seed", "0",
                      *extra)
    check_summary(record, 50)
    assert 0.0 <= record["infeasible_share"] < 1.0
    rejected = record["rejected_draws"]
    assert record["infeasible_share"] == pytest.approx(rejected / (rejected + 50))
    speed = record["config"]["sampling"]["speed_range"]
    assert speed == ([0.05, 0.2] if moving else [0.0, 0.0])
    assert record["config"]["controller_config"]["lambda_mode"] == "smooth"


def test_named_scenario(tmp_path: Path) -> None:
    record = evaluate(tmp_path, "--scenario", "on_path", "--controller", "report", "--alpha", "0.5")
    check_summary(record, 1)
    assert record["config"]["frames"] == 100
    assert list(record["scenarios"]) == ["on_path"]
    assert record["config"]["alpha"] == 0.5


def test_all_scenarios(tmp_path: Path) -> None:
    record = evaluate(tmp_path, "--scenario", "all")
    check_summary(record, len(NAMED))
    assert list(record["scenarios"]) == list(NAMED)
    assert record["scenarios"]["free"]["success_rate"] == 1.0


def test_constant_lambda_default_controller(tmp_path: Path) -> None:
    record = evaluate(tmp_path, "--scenario", "free", "--alpha", "0.7", "--constant-lambda")
    cfg = record["config"]["controller_config"]
    assert cfg["lambda_mode"] == "constant" and cfg["alpha"] == 0.7
    assert cfg["unilateral"] is True  # the rest of the default controller is kept


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scenario", "nowhere"], "invalid choice"),
        (["--episodes", "-5"], "positive integer"),
        (["--episodes", "0"], "positive integer"),
        (["--policy", "no/such/model.zip"], "does not exist"),
        (["--policy", "random", "--controller", "report"], "baseline only"),
        (["--controller", "report", "--constant-lambda"], "--constant-lambda"),
        (["--protocol", "report", "--moving"], "--moving"),
        (["--alpha", "-1"], "alpha"),
    ],
)
def test_bad_arguments(args: list[str], message: str) -> None:
    proc = run(EVALUATE, *args)
    assert proc.returncode != 0
    assert message in proc.stderr


def test_plot_distance_writes_six_pngs(tmp_path: Path) -> None:
    proc = run(PLOT, "--out", str(tmp_path), "--frames", "30")
    assert proc.returncode == 0, proc.stderr
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == sorted(f"fig{i}_{name}.png" for i, name in enumerate(NAMED, start=1))
    for name in pngs:
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
