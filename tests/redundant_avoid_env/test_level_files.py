"""Levels are data over a scenario: one file each, derived from the level before, registered from the list."""

from __future__ import annotations

import gymnasium as gym
import pytest

import redundant_avoid_env
from redundant_avoid_env.config import EnvConfig
from redundant_avoid_env.levels import LEVELS, MAX_EPISODE_STEPS, Level, level0, level1, level2, register_levels
from redundant_avoid_env.scenarios import get_scenario


def test_the_registered_levels_are_the_level_files() -> None:
    # The existing levels keep their ids and order (a new level file adds to the end).
    assert tuple(LEVELS)[:3] == ("RedundantAvoid-v0", "RedundantAvoidLevel1-v0", "RedundantAvoidLevel2-v0")
    assert [LEVELS[i] for i in LEVELS][:3] == [level0.LEVEL, level1.LEVEL, level2.LEVEL]
    assert redundant_avoid_env.LEVELS is LEVELS
    # Level 2 derives from level 1, which derives from level 0: each changes only what it names.
    assert level1.LEVEL.kwargs == {"scenario": "trap"}
    assert level2.LEVEL.kwargs == {"scenario": "crowded", "n_obstacles": 5, "obstacle_speed_range": (0.05, 0.3),
                                   "base_keepout": 2.0}
    for level in LEVELS.values():
        spec = gym.spec(level.env_id)
        assert (spec.kwargs, spec.max_episode_steps, spec.reward_threshold) == (
            level.kwargs, level.max_episode_steps, level.reward_threshold)
        assert level.max_episode_steps == MAX_EPISODE_STEPS
        get_scenario(EnvConfig(**level.kwargs).scenario)  # each is data over a registered scenario


def test_a_derived_level_registers_and_runs() -> None:
    toy = level1.LEVEL.derive("RedundantAvoidToyLevel-v0", 9, 1.0, max_episode_steps=20, scenario="trap_moving",
                              n_obstacles=2)
    assert toy.kwargs == {"scenario": "trap_moving", "n_obstacles": 2} and level1.LEVEL.kwargs == {"scenario": "trap"}
    try:
        assert register_levels(toy) == {toy.env_id: toy}
        env = gym.make(toy.env_id)
        env.reset(seed=3)
        steps = 0
        truncated = terminated = False
        while not (terminated or truncated):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            steps += 1
        assert steps <= 20 and env.unwrapped.config.n_obstacles == 2
    finally:
        gym.envs.registration.registry.pop(toy.env_id, None)


def test_a_level_is_a_plain_record() -> None:
    assert Level("X-v0", 0) == Level("X-v0", 0, {}, MAX_EPISODE_STEPS, 0.0)
    with pytest.raises(TypeError):
        level0.LEVEL.derive("Y-v0")  # type: ignore[call-arg]
