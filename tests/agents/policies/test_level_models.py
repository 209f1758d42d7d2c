"""The level models load pickle-free and run on their level's episodes: the planner's clones (models/level*_bc) and
the residuals trained through the safety shield (models/level*_residual_shield, deployed under it, sampling)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.harness import evaluate
from agents.policies.registry import resolve_policy

MODELS = Path(__file__).resolve().parents[3] / "models"
LEVEL_MODELS = {"level1_residual_bc": ("RedundantAvoidLevel1-v0", "residual"),
                "level1_direct_bc": ("RedundantAvoidLevel1-v0", "joint_velocity"),
                "level2_residual_bc": ("RedundantAvoidLevel2-v0", "residual"),
                "level2_direct_bc": ("RedundantAvoidLevel2-v0", "joint_velocity")}


@pytest.mark.parametrize("name", sorted(LEVEL_MODELS))
def test_level_model_runs_on_its_level(name: str) -> None:
    env_id, action_mode = LEVEL_MODELS[name]
    config = json.loads((MODELS / name / "config.json").read_text())
    assert config["format"] == "redundant-avoid/mlp-v1" and config["env_id"] == env_id
    assert config["env_kwargs"]["obstacle_side_features"] is True and config["env_kwargs"]["link_features"] is True
    assert "n_obstacles" not in config["env_kwargs"]  # the level's own arguments come with its env id
    policy = resolve_policy(str(MODELS / name))
    assert policy.env_kwargs["action_mode"] == action_mode
    report = evaluate(str(MODELS / name), 4, 77, env_id=env_id, n_envs=2)
    results = next(iter(report.results.values()))
    assert results.episodes == 4 and np.all(np.isfinite(results.path_length))


SHIELD_MODELS = {"level1_residual_shield": "RedundantAvoidLevel1-v0",
                 "level2_residual_shield": "RedundantAvoidLevel2-v0",
                 "level1_direct_shield": "RedundantAvoidLevel1-v0", "level2_direct_shield": "RedundantAvoidLevel2-v0",
                 "level3_direct_shield": "RedundantAvoidLevel3-v0"}


@pytest.mark.parametrize("name", sorted(SHIELD_MODELS))
def test_shielded_model_runs_under_the_shield_sampling_reproducibly(name: str) -> None:
    env_id = SHIELD_MODELS[name]
    config = json.loads((MODELS / name / "config.json").read_text())
    assert config["env_id"] == env_id and config["env_wrapper"]["shield"]["inner_residual_scale"] == 0.5
    assert config["deterministic"] is False and len(config["action_std"]) == 6
    policy = resolve_policy(str(MODELS / name))
    assert policy.env_kwargs == {"action_mode": "residual", "residual_scale": 2.0}  # the shield's full authority
    first, again = (next(iter(evaluate(str(MODELS / name), 30, 91, env_id=env_id, n_envs=10).results.values()))
                    for _ in range(2))
    np.testing.assert_array_equal(first.success, again.success)  # the same seed, the same draws
    np.testing.assert_array_equal(first.steps_to_goal, again.steps_to_goal)
    # Held out they reach 82-89 % (level 1) and 98.7 % (level 2) with < 1 % collisions; 30 episodes: far above 50 %.
    # Level 3's reaches 63.7 % (the shield alone 42.4 %): at least 12 of 30.
    assert first.success.sum() >= (12 if env_id == "RedundantAvoidLevel3-v0" else 18) and first.collided.sum() <= 1
