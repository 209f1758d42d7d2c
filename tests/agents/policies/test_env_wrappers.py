"""Env wrappers by name: a run folder's ``env_wrapper`` entry (or the older ``shield`` one) deploys its policy under the
wrapper it was trained with."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from agents.policies.env_wrappers import ENV_WRAPPERS, env_wrapper_of, wrapper_env_kwargs
from agents.policies.registry import resolve_policy
from agents.policies.shield import ShieldConfig, ShieldedPolicy
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

MODELS = Path(__file__).resolve().parents[3] / "models"


def test_the_legacy_shield_entry_reads_as_the_env_wrapper() -> None:
    settings = {"inner_output": "command"}
    assert env_wrapper_of({"shield": settings}) == env_wrapper_of({"env_wrapper": {"shield": settings}})
    assert env_wrapper_of({"shield": None}) is None and env_wrapper_of({}) is None
    assert env_wrapper_of({"env_wrapper": {"shield": {}}}) == {"shield": ShieldConfig().to_dict()}
    with pytest.raises(ValueError, match="unknown wrappers"):
        env_wrapper_of({"env_wrapper": {"filter": {}}})
    with pytest.raises(ValueError, match="an object"):
        env_wrapper_of({"env_wrapper": ["shield"]})


def test_a_wrapper_sets_its_env_arguments_and_checks_the_action_mode() -> None:
    assert wrapper_env_kwargs({"shield": {}}) == dict(ENV_WRAPPERS["shield"].env_kwargs)
    with pytest.raises(ValueError, match="action_mode residual"):
        wrapper_env_kwargs({"shield": {}}, "joint_velocity")


def test_a_model_with_the_legacy_shield_entry_is_deployed_as_the_shipped_one(tmp_path: Path) -> None:
    legacy = tmp_path / "legacy"
    shutil.copytree(MODELS / "level1_direct_shield", legacy)
    record = json.loads((legacy / "config.json").read_text())
    record["shield"] = record.pop("env_wrapper")["shield"]
    (legacy / "config.json").write_text(json.dumps(record))
    shipped, old = resolve_policy(MODELS / "level1_direct_shield"), resolve_policy(legacy)
    assert shipped.env_kwargs == old.env_kwargs and shipped.env_kwargs["residual_scale"] == 2.0
    env = RedundantAvoidVectorEnv(num_envs=3, scenario="trap", **shipped.env_kwargs)
    try:
        obs, _ = env.reset(seed=4)
        a, b = shipped.build(env), old.build(env)
        assert isinstance(a, ShieldedPolicy) and isinstance(b, ShieldedPolicy)
        assert (a(obs) == b(obs)).all()
    finally:
        env.close()
