"""agents.evaluation.heldout (scripts/heldout_levels.py): held-out runs split over sub-env groups are the one run's
episodes."""

from __future__ import annotations

import json
from pathlib import Path

from agents.evaluation.heldout import heldout_main


def test_groups_give_the_single_runs_episodes(tmp_path: Path) -> None:
    one, split = tmp_path / "one.json", tmp_path / "split.json"
    common = ["--policy", "baseline", "--env-id", "RedundantAvoidLevel1-v0", "--episodes", "8", "--seed", "7",
              "--n-envs", "4"]
    assert heldout_main([*common, "--json", str(one)]) == 0
    assert heldout_main([*common, "--groups", "2", "--json", str(split)]) == 0
    a, b = json.loads(one.read_text()), json.loads(split.read_text())
    assert a["per_episode"] == b["per_episode"] and len(a["per_episode"]["success"]) == 8
    assert a["success"]["count"] == a["per_episode"]["success"].count("1")
    lo, hi = a["success"]["ci95"]
    assert 0.0 <= lo <= a["success"]["rate"] <= hi <= 1.0


def test_merge_joins_groups_in_order(tmp_path: Path) -> None:
    common = ["--policy", "baseline", "--env-id", "RedundantAvoidLevel1-v0", "--episodes", "8", "--seed", "7",
              "--n-envs", "4", "--groups", "2"]
    for g in (1, 0):
        assert heldout_main([*common, "--only", str(g), "--json", str(tmp_path / f"g{g}.json")]) == 0
    whole = tmp_path / "whole.json"
    assert heldout_main([*common, "--json", str(whole)]) == 0
    merged = tmp_path / "merged.json"
    assert heldout_main(["--merge", str(tmp_path / "g1.json"), str(tmp_path / "g0.json"), "--json", str(merged)]) == 0
    assert json.loads(merged.read_text())["per_episode"] == json.loads(whole.read_text())["per_episode"]
