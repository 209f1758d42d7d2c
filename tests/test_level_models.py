"""The policies learned from the planner (models/level*_bc) load pickle-free and run on their level's episodes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents.evaluation import evaluate
from agents.policies import resolve_policy

MODELS = Path(__file__).resolve().parents[1] / "models"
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
