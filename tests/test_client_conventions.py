"""What third-party clients rely on, beyond Gymnasium's checkers: Python's ``TypeError`` for an unknown argument,
numbers-only ``info`` whose reset keys reappear at every step, and a batched env whose ``info`` is Gymnasium's
``SyncVectorEnv``'s over the same single envs, key for key, in every autoreset mode."""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from helpers_info import assert_same_info

import redundant_avoid_env  # noqa: F401  (registers the ids)
from redundant_avoid_env.config import scenario_code, scenario_codes, scenario_name
from redundant_avoid_env.info import RESET_INFO_KEYS, step_values
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv


# -- 1. unknown arguments -----------------------------------------------------------------------------------
@pytest.mark.parametrize("make", [lambda **kw: gym.make("RedundantAvoid-v0", **kw),
                                  lambda **kw: RedundantAvoidVectorEnv(num_envs=2, **kw)], ids=["single", "vector"])
def test_unknown_argument_is_pythons_type_error(make: Any) -> None:
    with pytest.raises(TypeError) as raised:
        make(frameskip=4)
    message = str(raised.value)
    # The standard wording, which TorchRL's GymEnv parses to retry without the argument...
    assert message.startswith("__init__() got an unexpected keyword argument 'frameskip'")
    # ... and still the list of what the env takes.
    assert "the env's arguments are" in message and "'scenario'" in message
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'bogus' \(and \['frameskip'\]\)"):
        make(frameskip=4, bogus=1)


# -- 2. numbers only; the reset keys at every step ------------------------------------------------------------
def _assert_numbers_only(info: dict[str, Any]) -> None:
    for key, value in info.items():
        assert isinstance(value, (np.number, np.ndarray)), (key, type(value))
        assert np.asarray(value).dtype.kind in "biuf", (key, np.asarray(value).dtype)


@pytest.mark.parametrize("env_id", ["RedundantAvoid-v0", "RedundantAvoidLevel1-v0", "RedundantAvoidLevel2-v0"])
def test_single_info_is_numbers_and_reset_keys_are_step_keys(env_id: str) -> None:
    env = gym.make(env_id)
    _, reset_info = env.reset(seed=3)
    assert set(reset_info) == set(RESET_INFO_KEYS)
    _assert_numbers_only(reset_info)
    name = gym.spec(env_id).kwargs.get("scenario", "random")
    assert scenario_name(reset_info["scenario"]) == name
    assert env.unwrapped.metadata["scenarios"] == scenario_codes()
    for _ in range(5):
        *_, step_info = env.step(env.action_space.sample())
        assert set(reset_info) <= set(step_info)
        _assert_numbers_only(step_info)
        # The episode's entries stay the reset's; the dtypes stay the same from step to step.
        assert step_info["scenario"] == reset_info["scenario"]
        assert step_info["infeasible_draws"] == reset_info["infeasible_draws"]
    assert isinstance(step_info["goal_distance"], np.float64) and isinstance(step_info["n_collisions"], np.int64)
    assert step_info["is_success"].shape == () and step_info["is_success"].dtype == np.bool_
    assert json.dumps(float(step_info["goal_distance"]))  # plain conversions work
    env.close()


def test_scenario_name_rejects_what_is_not_a_code() -> None:
    for bad in ("random", 1.0, -1, len(scenario_codes()), np.array([1, 2])):
        with pytest.raises(ValueError, match="code must be an integer scenario code"):
            scenario_name(bad)
    assert scenario_name(np.int64(scenario_codes().index("crowded"))) == "crowded"


def test_a_scenario_registered_later_gets_the_next_code() -> None:
    """The codes are the registration order: the built-in ones keep theirs, a new scenario is numbered after."""
    from redundant_avoid_env.scenarios import get_scenario, register_scenario, unregister_scenario
    from redundant_avoid_env.scenarios.trap import TrapScenario

    before = scenario_codes()
    register_scenario(TrapScenario("my_trap", "a trap, registered by a user", min_obstacles=1, moving=False))
    try:
        assert scenario_codes() == (*before, "my_trap") and scenario_code("my_trap") == len(before)
        env = gym.make("RedundantAvoid-v0", scenario="my_trap")
        _, info = env.reset(seed=0)
        assert scenario_name(info["scenario"]) == "my_trap"
        assert env.unwrapped.metadata["scenarios"][info["scenario"]] == "my_trap"
        assert get_scenario("crowded") and scenario_code("crowded") == before.index("crowded")
    finally:
        unregister_scenario("my_trap")


# -- 3. the batched env's info is SyncVectorEnv's ------------------------------------------------------------
CASES = [
    ("random", {}),  # the compiled strict sampler, restarts in the step's own pass
    ("trap", {"scenario": "trap", "n_obstacles": 2}),  # restarts by loading after the step
    ("crowded", {"scenario": "crowded", "n_obstacles": 5, "obstacle_speed_range": (0.05, 0.3),
                 "base_keepout": 2.0, "terminate_on_collision": True}),
]


@pytest.mark.parametrize("mode", list(AutoresetMode), ids=lambda m: m.name)
@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_batched_info_equals_sync_vector_env(mode: AutoresetMode, case: tuple[str, dict[str, Any]]) -> None:
    _, kwargs = case
    n, limit = 4, 25  # short episodes: many autoresets in a few hundred steps
    ours = RedundantAvoidVectorEnv(num_envs=n, max_episode_steps=limit, autoreset_mode=mode, **kwargs)
    theirs = SyncVectorEnv([lambda: gym.make("RedundantAvoid-v0", max_episode_steps=limit, **kwargs)
                            for _ in range(n)], autoreset_mode=mode)
    obs_a, info_a = ours.reset(seed=11)
    obs_b, info_b = theirs.reset(seed=11)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert_same_info(info_a, info_b, "reset")
    rng = np.random.default_rng(0)
    ended = np.zeros(n, dtype=bool)
    seen = {"final_info": 0, "restarted": 0, "masked_resets": 0, "in_order": 0}
    for t in range(300):
        if mode == AutoresetMode.DISABLED and np.any(ended):
            obs_a, info_a = ours.reset(options={"reset_mask": ended.copy()})
            obs_b, info_b = theirs.reset(options={"reset_mask": ended.copy()})
            assert_same_info(info_a, info_b, f"masked reset before step {t}")
            np.testing.assert_array_equal(obs_a, obs_b)
            seen["masked_resets"] += 1
        action = rng.uniform(-1, 1, (n, 6)).astype(np.float32)
        a, b = ours.step(action), theirs.step(action)
        for x, y, name in zip(a[:4], b[:4], ("obs", "reward", "terminated", "truncated"), strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {t}: {name}")
        assert_same_info(a[4], b[4], f"step {t}")
        if "final_info" not in b[4] and not (mode == AutoresetMode.NEXT_STEP and np.any(ended)):
            assert list(a[4]) == list(b[4]), f"step {t}: key order"  # no restart: the single env's, masks after
            seen["in_order"] += 1
        seen["final_info"] += int("final_info" in b[4])
        seen["restarted"] += int(mode == AutoresetMode.NEXT_STEP and np.any(ended))
        ended = a[2] | a[3]
    ours.close()
    theirs.close()
    # Every path of the comparison was exercised.
    assert seen["in_order"] >= 100
    if mode == AutoresetMode.SAME_STEP:
        assert seen["final_info"] >= 5
    elif mode == AutoresetMode.NEXT_STEP:
        assert seen["restarted"] >= 5
    else:
        assert seen["masked_resets"] >= 5


def test_full_reset_info_and_per_env_scenarios_equal_sync_vector_env() -> None:
    """Per-sub-env options (a scenario each) report each sub-env's scenario code, as SyncVectorEnv's sub-envs do."""
    options = [{"scenario": "on_path"}, None, {"scenario": "failure"}]
    ours = RedundantAvoidVectorEnv(num_envs=3, scenario="trap")
    _, info = ours.reset(seed=5, options={"env_options": options})
    expected = []
    for i, row in enumerate(options):
        env = gym.make("RedundantAvoid-v0", scenario="trap")
        expected.append(env.reset(seed=5 + i, options=row)[1])
    for key in RESET_INFO_KEYS:
        np.testing.assert_array_equal(info[key], [e[key] for e in expected], err_msg=key)
        assert info["_" + key].all()
    assert [scenario_name(c) for c in info["scenario"]] == ["on_path", "trap", "failure"]
    *_, step_info = ours.step(np.zeros((3, 6), np.float32))
    np.testing.assert_array_equal(step_info["scenario"], info["scenario"])


def test_step_values_read_an_ended_sub_env_from_final_info() -> None:
    """SAME_STEP: the step's values of every sub-env, also when some or all of them ended (the top level then holds
    their reset info only)."""
    venv = RedundantAvoidVectorEnv(num_envs=3, max_episode_steps=4, autoreset_mode=AutoresetMode.SAME_STEP)
    twin = RedundantAvoidVectorEnv(num_envs=3, max_episode_steps=100, autoreset_mode=AutoresetMode.SAME_STEP)
    venv.reset(seed=2)
    twin.reset(seed=2)
    zeros = np.zeros((3, 6), np.float32)
    for t in range(4):
        *_, info = venv.step(zeros)
        *_, expected = twin.step(zeros)  # the same steps, never ending
        for key in ("controller_action", "goal_distance", "is_success"):
            np.testing.assert_array_equal(step_values(info, key), expected[key], err_msg=f"{key} step {t}")
    assert "controller_action" not in info and info["_final_info"].all()  # every sub-env ended at step 4
