"""The benchmark library behind scripts/bench_env.py: interleaved repeats and ratios per repeat (timers faked)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents.evaluation import benchmarks


def test_measure_warms_up_then_interleaves_the_cases() -> None:
    calls: list[str] = []

    def timer(name: str, value: float):
        def run() -> float:
            calls.append(name)
            return value

        return run

    cases = {benchmarks.REFERENCE: ("steps/s", timer("ref", 10.0)), "x": ("steps/s", timer("x", 25.0))}
    samples = benchmarks.measure(cases, repeats=2)
    assert calls == ["ref", "x"] * 3  # one untimed round, then every case once per repeat
    assert samples == {benchmarks.REFERENCE: [10.0, 10.0], "x": [25.0, 25.0]}


def test_env_table_takes_the_ratio_per_repeat_and_none_for_seconds() -> None:
    cases = {benchmarks.REFERENCE: ("steps/s", lambda: 0.0), "fast": ("steps/s", lambda: 0.0),
             "eval": ("s", lambda: 0.0)}
    # Load halves the reference in the second repeat and the case with it: the ratio stays 2, the medians do not.
    samples = {benchmarks.REFERENCE: [100.0, 50.0, 100.0], "fast": [200.0, 100.0, 200.0], "eval": [1.0, 2.0, 3.0]}
    text, rows = benchmarks.env_table(cases, samples)
    by_case = {row["case"]: row for row in rows}
    assert by_case["fast"]["ratio_vs_reacher"] == pytest.approx(2.0)
    assert by_case["eval"]["ratio_vs_reacher"] is None and by_case["eval"]["median"] == 2.0
    assert "2.00x" in text and f"(median {benchmarks.REFERENCE}: 100 steps/s)" in text


def test_bench_env_command_line_writes_its_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench.json"
    assert benchmarks.bench_env_main(["--repeats", "1", "--steps", "20", "--vector-sizes", "2", "--vector-steps",
                                      "5", "--no-eval", "--json", str(out)]) == 0
    record = json.loads(out.read_text())
    names = [row["case"] for row in record["cases"]]
    assert names[0] == benchmarks.REFERENCE and "RedundantAvoid-v0 vector N=2 residual" in names
    assert all(row["median"] > 0 for row in record["cases"]) and record["repeats"] == 1
    assert "vs Reacher" in capsys.readouterr().out
