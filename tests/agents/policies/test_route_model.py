"""The shipped distilled route network: deployed by path as its config.json composes it (network + shield)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.harness import evaluate
from agents.policies.model_files import load_mlp_policy
from agents.policies.registry import resolve_policy
from agents.policies.route import RouteExecutor
from agents.policies.shield import ShieldedPolicy
from redundant_avoid_env import LEVELS
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

MODEL = Path(__file__).resolve().parents[3] / "models" / "level1_route_distilled"
LEVEL1 = "RedundantAvoidLevel1-v0"


def test_config_records_the_composition() -> None:
    config = json.loads((MODEL / "config.json").read_text())
    assert config["env_id"] == LEVEL1 and config["deterministic"] is True
    executor = RouteExecutor.from_dict(config["env_wrapper"]["route"])
    assert executor.shield.inner_output == "command" and executor.route.lookahead >= 1
    assert not list(MODEL.glob("*.zip")) and not list(MODEL.glob("*.pkl"))


def test_resolver_deploys_network_under_the_shield() -> None:
    resolved = resolve_policy(MODEL)
    assert resolved.env_kwargs["action_mode"] == "residual" and resolved.env_kwargs["residual_scale"] == 2.0
    venv = RedundantAvoidVectorEnv(num_envs=4, **{**LEVELS[LEVEL1].kwargs, **resolved.env_kwargs})
    obs, _ = venv.reset(seed=5000)
    predict = resolved.build(venv)
    assert isinstance(predict, ShieldedPolicy)
    gain = RouteExecutor.from_dict(json.loads((MODEL / "config.json").read_text())["env_wrapper"]["route"]).route.gain
    network = load_mlp_policy(MODEL)
    # The shield's proposal is the network's route command (times the gain); its action applies the shielded one.
    np.testing.assert_allclose(predict.proposal(obs), np.clip(gain * network(obs), -1, 1), atol=1e-6)
    action = predict(obs)
    venv.close()
    assert action.shape == (4, 6) and np.all(np.abs(action) <= 1.0)


def test_smoke_episodes_are_seeded_and_safe() -> None:
    first = evaluate(str(MODEL), 6, 5000, env_id=LEVEL1, n_envs=3)
    again = evaluate(str(MODEL), 6, 5000, env_id=LEVEL1, n_envs=3)
    assert first.record["success_rate"] == again.record["success_rate"]
    np.testing.assert_array_equal(first.results[LEVEL1].steps_to_goal, again.results[LEVEL1].steps_to_goal)
    assert first.record["collision_rate"] == 0.0  # the shield executes it


def test_route_settings_reject_unknown_keys() -> None:
    with pytest.raises(ValueError, match="unknown route settings"):
        RouteExecutor.from_dict({"lookahead": 4, "speed": 2})
