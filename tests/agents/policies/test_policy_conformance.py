"""Every registered policy, and every shipped model, passes the same conformance checks: it runs on every level it
claims (a named policy: all registered levels, in each action mode it declares; a model: the level in its
config.json), its actions respect the env's action space, and it is deterministic under a seed (two builds with the
same seed on the same seeded episodes act identically)."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from agents.policies.registry import _REGISTRY, registered_policies, resolve_policy
from redundant_avoid_env import LEVEL_IDS

MODELS = Path(__file__).resolve().parents[3] / "models"
N_ENVS, STEPS, SEED = 2, 4, 7


def named_cases() -> list[tuple[str, str, str]]:
    return [(name, level, mode) for name in registered_policies() for level in LEVEL_IDS
            for mode in _REGISTRY[name].action_modes]


def model_cases() -> list[tuple[str, str]]:
    return [(f"models/{p.parent.name}", json.loads(p.read_text()).get("env_id", "RedundantAvoid-v0"))
            for p in sorted(MODELS.glob("*/config.json"))]


def _actions(spec: str, level: str, seed: int, action_mode: str | None = None) -> list[np.ndarray]:
    policy = resolve_policy(spec if not spec.startswith("models/") else MODELS.parent / spec, seed,
                            action_mode=action_mode)
    env = gym.make_vec(level, num_envs=N_ENVS, vectorization_mode="vector_entry_point", **policy.env_kwargs)
    try:
        predict = policy.build(env)
        space = env.single_action_space
        obs, _ = env.reset(seed=SEED)
        taken = []
        for _ in range(STEPS):
            action = np.asarray(predict(obs))
            assert action.shape == (N_ENVS, *space.shape), (spec, action.shape)
            assert np.all(np.isfinite(action)), spec
            assert np.all(action >= space.low) and np.all(action <= space.high), (spec, action)
            taken.append(action.copy())
            obs, *_ = env.step(action)
        return taken
    finally:
        env.close()


def test_every_registered_policy_is_covered() -> None:
    assert {name for name, _, _ in named_cases()} == set(registered_policies())
    assert {level for _, level, _ in named_cases()} == set(LEVEL_IDS)


@pytest.mark.parametrize(("name", "level", "mode"), named_cases(), ids=lambda v: str(v))
def test_registered_policy_conforms(name: str, level: str, mode: str) -> None:
    first = _actions(name, level, seed=1, action_mode=mode)
    again = _actions(name, level, seed=1, action_mode=mode)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(("spec", "level"), model_cases(), ids=lambda v: str(v))
def test_shipped_model_conforms_on_its_level(spec: str, level: str) -> None:
    assert level in LEVEL_IDS, f"{spec} claims {level}, not a registered level"
    first, again = _actions(spec, level, seed=1), _actions(spec, level, seed=1)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
