"""``RedundantAvoidPenalized-v0``: level 0 under the direct learners' training reward, registered as an id. Only the
reward and ``terminated`` differ from the level; the hyperparameter entry of the id trains on the same env in the
zoo's form and in this project's loader."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import redundant_avoid_env
from redundant_avoid_env import LEVELS, TRAINING_VARIANTS
from redundant_avoid_env.levels import penalized

VARIANT = "RedundantAvoidPenalized-v0"


def test_the_variant_is_level_0_with_the_training_reward() -> None:
    assert VARIANT in TRAINING_VARIANTS and VARIANT not in LEVELS and VARIANT not in redundant_avoid_env.LEVEL_IDS
    spec, level = gym.spec(VARIANT), gym.spec("RedundantAvoid-v0")
    assert spec.entry_point == level.entry_point and spec.vector_entry_point == level.vector_entry_point
    assert spec.max_episode_steps == level.max_episode_steps and spec.reward_threshold == penalized.REWARD_THRESHOLD
    env = gym.make(VARIANT)
    same = gym.make("RedundantAvoid-v0", **penalized.TRAINING_REWARD)
    plain = gym.make("RedundantAvoid-v0")
    try:
        assert env.unwrapped.config == same.unwrapped.config != plain.unwrapped.config
        assert env.unwrapped.config.collision_penalty == 30.0 and env.unwrapped.config.terminate_on_collision
    finally:
        for e in (env, same, plain):
            e.close()


def test_same_episodes_as_level_0_until_a_collision_and_a_stronger_penalty_there() -> None:
    """Same starts and dynamics as level 0; the rewards differ only at collisions (and near-misses), and the
    variant's episode ends at its first collision."""
    env, plain = gym.make(VARIANT), gym.make("RedundantAvoid-v0")
    rng = np.random.default_rng(0)
    collided = 0
    try:
        for seed in range(40):
            obs, _ = env.reset(seed=seed)
            obs_plain, _ = plain.reset(seed=seed)
            np.testing.assert_array_equal(obs, obs_plain)
            for _ in range(200):
                action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
                obs, reward, terminated, truncated, info = env.step(action)
                obs_plain, reward_plain, terminated_plain, truncated_plain, info_plain = plain.step(action)
                np.testing.assert_array_equal(obs, obs_plain)
                if info["collided"]:
                    assert terminated and reward < reward_plain - 20.0  # 30 against 2 per step in collision
                    collided += 1
                    break
                assert reward <= reward_plain  # the near-miss cost only takes away
                assert terminated == terminated_plain and truncated == truncated_plain
                if terminated or truncated:
                    break
    finally:
        env.close()
        plain.close()
    assert collided > 0  # random actions collide: the check above ran


def test_the_variant_passes_gymnasiums_checker_and_has_a_vector_twin() -> None:
    env = gym.make(VARIANT)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()
    venv = gym.make_vec(VARIANT, num_envs=3, vectorization_mode="vector_entry_point")
    assert venv.unwrapped.config.collision_penalty == 30.0
    obs, _ = venv.reset(seed=0)
    assert obs.shape[0] == 3
    venv.close()


def test_the_module_id_works_without_the_import() -> None:
    import subprocess
    import sys

    code = ("import gymnasium as gym; e = gym.make('redundant_avoid_env:RedundantAvoidPenalized-v0'); "
            "print(e.unwrapped.config.collision_penalty)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "30.0", done.stderr[-2000:]


@pytest.mark.parametrize("algo", ["sac", "tqc"])
def test_the_variants_entry_trains_on_the_variant_in_both_forms(algo: str) -> None:
    """The zoo's form: the entry has no env_kwargs (the id carries the reward). This project's loader adds the
    variant's reward arguments, so that the entry equals the level's null-space entry with the override."""
    import yaml

    from agents.training.sb3 import default_hyperparams, load_hyperparams

    document = yaml.safe_load(default_hyperparams(algo).read_text())
    assert "env_kwargs" not in document[VARIANT]
    _, by_id = load_hyperparams(default_hyperparams(algo), VARIANT)
    _, by_override = load_hyperparams(default_hyperparams(algo), "RedundantAvoid-v0-end_effector_null_space",
                                      overrides=["env_kwargs.collision_penalty=30.0"])
    assert by_id["env_kwargs"] == by_override["env_kwargs"] == penalized.TRAINING_REWARD
    assert {k: v for k, v in by_id.items() if k != "n_timesteps"} == \
        {k: v for k, v in by_override.items() if k != "n_timesteps"}
    assert by_id["n_timesteps"] == 875000  # the shipped model's steps
    _, overridden = load_hyperparams(default_hyperparams(algo), VARIANT, overrides=["env_kwargs.collision_penalty=5"])
    assert overridden["env_kwargs"]["collision_penalty"] == 5  # an override still wins


def test_an_entry_for_an_unknown_env_is_refused(tmp_path) -> None:
    from agents.training.sb3 import load_hyperparams

    path = tmp_path / "hp.yml"
    path.write_text("RedundantAvoidElsewhere-v0:\n  n_envs: 2\n")
    with pytest.raises(ValueError, match="training variants"):
        load_hyperparams(path, "RedundantAvoidElsewhere-v0")
