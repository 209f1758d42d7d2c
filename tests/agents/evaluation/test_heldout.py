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


def test_a_sampled_policy_split_over_processes_acts_as_in_one(tmp_path: Path) -> None:
    """A sampled model (SAC's squashed Gaussian) gets the noise of its rows in the whole batch in each group, so
    ``--workers 2`` and ``--groups 4`` give the one-process run's episodes, outcome for outcome."""
    runs = {}
    common = ["--policy", "models/level0_ee_ns_sac_margin", "--env-id", "RedundantAvoid-v0", "--episodes", "200",
              "--seed", "5000", "--n-envs", "40"]
    for name, extra in (("one", []), ("workers", ["--workers", "2"]), ("groups", ["--groups", "4"])):
        assert heldout_main([*common, *extra, "--json", str(tmp_path / f"{name}.json")]) == 0
        runs[name] = json.loads((tmp_path / f"{name}.json").read_text())["per_episode"]
    assert runs["one"] == runs["workers"] == runs["groups"]
    assert len(runs["one"]["success"]) == 200 and 0 < runs["one"]["success"].count("1") < 200


def test_a_row_window_must_fit_its_batch() -> None:
    import pytest

    from agents.evaluation.harness import evaluate

    for window, match in (((38, 40), "do not fit"), ((0, 40, 1), "first, total"), ((-1, 40), "row_window first")):
        with pytest.raises(ValueError, match=match):
            evaluate("baseline", 4, 0, env_id="RedundantAvoid-v0", n_envs=4, row_window=window)
    with pytest.raises(ValueError, match="no workers"):
        evaluate("baseline", 4, 0, env_id="RedundantAvoid-v0", n_envs=4, row_window=(0, 8), workers=2)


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
