"""The env engine over several processes gives each episode the serial run's outcome; --deterministic chooses how
a model acts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents.cli import compare, evaluate_main
from agents.evaluation.harness import evaluate, run_episodes
from agents.evaluation.parallel import run_episodes_parallel
from agents.policies.registry import resolve_policy
from redundant_avoid_env import LEVELS

ROOT = Path(__file__).resolve().parents[3]
SAMPLED_MODEL = ROOT / "models" / "level1_direct_shield"  # config.json: deterministic false
LEVEL1, LEVEL2 = "RedundantAvoidLevel1-v0", "RedundantAvoidLevel2-v0"
OUTCOMES = ("success", "collided", "reached", "steps_to_goal")
MEASURES = ("min_clearance", "path_length", "smoothness", "final_distance")
FIELDS = OUTCOMES + MEASURES


def _episode_kwargs(spec: str, env_id: str) -> dict:
    level = LEVELS[env_id]
    return {**resolve_policy(spec).env_kwargs, **level.kwargs, "max_episode_steps": level.max_episode_steps}


def _same(serial, parallel, exact: bool = True) -> None:
    for name in OUTCOMES:
        np.testing.assert_array_equal(getattr(serial.results, name), getattr(parallel.results, name), err_msg=name)
    # A network's float32 product may round differently for another batch size (~1e-7, grown by the closed loop).
    for name in MEASURES:
        if exact:
            np.testing.assert_array_equal(getattr(serial.results, name), getattr(parallel.results, name), name)
        else:
            np.testing.assert_allclose(getattr(serial.results, name), getattr(parallel.results, name), rtol=1e-3,
                                       err_msg=name)
    assert serial.infeasible_draws == parallel.infeasible_draws


@pytest.mark.parametrize("spec, env_id, episodes, n_envs", [
    ("baseline", LEVEL2, 23, 7),  # uneven quotas and blocks
    ("random", LEVEL1, 12, 6),  # draws for its whole batch each step
    ("shield_noise", LEVEL1, 10, 5),  # seeded Gaussian residuals under the shield
    (str(SAMPLED_MODEL), LEVEL1, 10, 5),  # a sampled network under the shield
])
def test_parallel_outcomes_are_the_serial_ones(spec: str, env_id: str, episodes: int, n_envs: int) -> None:
    kwargs = _episode_kwargs(spec, env_id)
    serial = run_episodes(resolve_policy(spec, 31), episodes, 31, kwargs, n_envs)
    for workers in (2, 3):
        parallel = run_episodes_parallel(run_episodes, resolve_policy(spec, 31), episodes, 31, kwargs, n_envs,
                                         workers)
        _same(serial, parallel, exact=spec != str(SAMPLED_MODEL))


def test_parallel_planner_matches_serial() -> None:
    kwargs = _episode_kwargs("planner", LEVEL1)
    serial = run_episodes(resolve_policy("planner"), 2, 5000, kwargs, 2)
    _same(serial, run_episodes_parallel(run_episodes, resolve_policy("planner"), 2, 5000, kwargs, 2, workers=2))


def test_evaluate_workers_on_the_env_engine() -> None:
    one = evaluate("shield_noise", 12, 8, env_id=LEVEL1, n_envs=6)
    two = evaluate("shield_noise", 12, 8, env_id=LEVEL1, n_envs=6, workers=2)
    assert (one.record["config"]["workers"], two.record["config"]["workers"]) == (1, 2)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(one.results[LEVEL1], name), getattr(two.results[LEVEL1], name))


def test_deterministic_flag(tmp_path: Path) -> None:
    mean_json, sampled_json = tmp_path / "mean.json", tmp_path / "sampled.json"
    common = ["--policy", str(SAMPLED_MODEL), "--env-id", LEVEL1, "--episodes", "10", "--seed", "3", "--n-envs", "5"]
    assert evaluate_main([*common, "--deterministic", "--json", str(mean_json)]) == 0
    assert evaluate_main([*common, "--json", str(sampled_json)]) == 0
    mean, sampled = json.loads(mean_json.read_text()), json.loads(sampled_json.read_text())
    assert mean["config"]["deterministic"] is True and "deterministic" not in sampled["config"]
    # The mean action is the model's deterministic policy, what the library call gives.
    direct = evaluate(resolve_policy(SAMPLED_MODEL, 3, deterministic=True), 10, 3, env_id=LEVEL1, n_envs=5)
    assert mean["success_rate"] == direct.record["success_rate"]
    assert mean["mean_steps_to_goal"] != sampled["mean_steps_to_goal"]
    with pytest.raises(SystemExit):  # a named policy has no mean action to choose
        evaluate_main(["--policy", "shield", "--env-id", LEVEL1, "--episodes", "2", "--deterministic"])
    rows = compare(["shield", str(SAMPLED_MODEL)], episodes=5, seed=3, n_envs=5, env_id=LEVEL1, deterministic=True)
    assert rows[str(SAMPLED_MODEL)]["config"]["deterministic"] is True
