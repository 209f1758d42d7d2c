"""Per-step cost against the planner (agents/evaluation/policy_cost.py, scripts/bench_policies.py): the repeated
runs' summary takes each ratio against its own run's planner, and the script writes every run and the summary."""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import pytest

from agents.evaluation.policy_cost import PolicyCost, ratio_summary, summary_table

ROOT = Path(__file__).resolve().parents[3]
LEVEL0 = "RedundantAvoid-v0"


def _run(planner_us: float, policy_us: float, broken: bool = False) -> tuple[list[PolicyCost], dict]:
    costs = [PolicyCost("models/a", LEVEL0, policy_us, 2 * policy_us, 10, 10, 5)]
    if broken:
        costs.append(PolicyCost("models/b", LEVEL0, error="wrong observation size"))
    return costs, {LEVEL0: PolicyCost("planner", LEVEL0, planner_us, planner_us, 10, 10, 5)}


def test_the_summary_takes_each_ratio_against_its_own_runs_planner() -> None:
    # The same policy cost against a planner that moves between runs: 1/100, 1/50, 1/200.
    summary = ratio_summary([_run(1000.0, 10.0), _run(500.0, 10.0, broken=True), _run(2000.0, 10.0)])
    a = summary["models/a"]
    assert a["runs"] == 3 and "models/b" not in summary
    assert a["batched_median"] == pytest.approx(1 / 100) and a["batched_best"] == pytest.approx(1 / 200)
    assert a["batched_worst"] == pytest.approx(1 / 50) and a["single_median"] == pytest.approx(1 / 50)
    assert "| a | RedundantAvoid-v0 | 3 | 1/100 (1/200, 1/50) | 1/50 (1/100, 1/25) |" in summary_table(summary)


def test_bench_policies_repeats_writes_every_run_and_the_summary(tmp_path: Path, monkeypatch, capsys) -> None:
    out = tmp_path / "cost.json"
    argv = ["bench_policies.py", "--policies", "random", "--env-id", LEVEL0, "--n-envs", "2", "--batched-steps",
            "2", "--single-steps", "2", "--repeats", "2", "--json", str(out)]
    monkeypatch.setattr(sys, "argv", argv)
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(ROOT / "scripts" / "bench_policies.py"), run_name="__main__")
    assert done.value.code == 0
    record = json.loads(out.read_text())
    assert len(record["runs"]) == 2 and record["summary"]["random"]["runs"] == 2
    assert all(run["reference"][LEVEL0]["batched_us"] > 0 for run in record["runs"])
    assert "over the 2 runs" in capsys.readouterr().out
    monkeypatch.setattr(sys, "argv", [*argv[:-4], "--repeats", "0"])
    with pytest.raises(ValueError, match="--repeats"):
        runpy.run_path(str(ROOT / "scripts" / "bench_policies.py"), run_name="__main__")


def test_bench_repeats_measures_each_run_and_reports_it_as_it_ends(monkeypatch) -> None:
    from agents.evaluation import policy_cost

    planners = iter([1000.0, 500.0, 2000.0])
    monkeypatch.setattr(policy_cost, "bench_policies", lambda *args: _run(next(planners), 10.0))
    seen: list[tuple[int, float]] = []
    runs = policy_cost.bench_repeats(["models/a"], LEVEL0, repeats=3,
                                     on_run=lambda i, run: seen.append((i, run[1][LEVEL0].batched_us)))
    assert seen == [(0, 1000.0), (1, 500.0), (2, 2000.0)] and len(runs) == 3
    record = policy_cost.bench_record(runs)
    assert len(record["runs"]) == 3 and record["summary"]["models/a"]["batched_median"] == pytest.approx(1 / 100)
    # One run: its own record, no summary.
    assert set(policy_cost.bench_record(runs[:1])) == {"reference", "policies"}
    with pytest.raises(ValueError, match="repeats"):
        policy_cost.bench_repeats(["models/a"], LEVEL0, repeats=0)
    with pytest.raises(ValueError, match="runs"):
        policy_cost.bench_record([])
