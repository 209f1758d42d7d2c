"""The goal-conditioned ids for HER: Dict observations without goal-dependent entries, a vectorised
``compute_reward`` equal to the env's reward, the checker, the batched twin, and SB3's HerReplayBuffer."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import redundant_avoid_env  # noqa: F401
from redundant_avoid_env.goal_env import GOAL_LEVEL_IDS, RedundantAvoidGoalEnv

GOAL_IDS = [goal_id for goal_id, _, _ in GOAL_LEVEL_IDS]


def test_every_level_has_a_registered_goal_twin() -> None:
    # A level added later (level 3 came after the goal ids) must get its twin, with the level's arguments.
    from redundant_avoid_env.levels import LEVELS

    twins = {level_id: goal_id for goal_id, level_id, _ in GOAL_LEVEL_IDS}
    assert set(twins) == set(LEVELS)
    for level_id, goal_id in twins.items():
        assert gym.spec(goal_id).kwargs == gym.spec(level_id).kwargs
        assert gym.spec(goal_id).max_episode_steps == gym.spec(level_id).max_episode_steps


@pytest.mark.parametrize("goal_id", GOAL_IDS)
@pytest.mark.parametrize("mode", ["joint_velocity", "end_effector", "end_effector_null_space"])
def test_every_level_passes_the_checker(goal_id: str, mode: str) -> None:
    env = gym.make(goal_id, action_mode=mode)
    check_env(env.unwrapped, skip_render_check=True)
    observation, _ = env.reset(seed=2)
    assert set(observation) == {"observation", "achieved_goal", "desired_goal"}
    assert env.observation_space.contains(observation)


def _rollout(env: gym.Env, steps: int, seed: int) -> list[tuple]:
    observation, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        observation, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        out.append((observation, reward, info))
        if terminated or truncated:
            observation, _ = env.reset()
    return out


@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_compute_reward_batched_equals_per_sample_equals_the_env(reward_type: str) -> None:
    # Level 1 (an obstacle in the way) under random joint velocities: steps in collision among them.
    env = gym.make("RedundantAvoidGoalLevel1-v0", reward_type=reward_type, collision_cost=0.7)
    steps = _rollout(env, 300, seed=1)
    achieved = np.array([o["achieved_goal"] for o, _, _ in steps])
    desired = np.array([o["desired_goal"] for o, _, _ in steps])
    infos = np.array([info for _, _, info in steps])
    rewards = np.array([r for _, r, _ in steps])
    assert any(info["cost"] > 0 for info in infos)
    batched = env.unwrapped.compute_reward(achieved, desired, infos)
    single = [env.unwrapped.compute_reward(a, d, i) for a, d, i in zip(achieved, desired, infos, strict=True)]
    np.testing.assert_array_equal(batched, rewards)
    np.testing.assert_array_equal(single, rewards)
    # Relabelled with the achieved goal itself: success reward, less the collision cost.
    relabelled = env.unwrapped.compute_reward(achieved, achieved, infos)
    costs = np.array([i["cost"] for i in infos])
    np.testing.assert_allclose(relabelled, -0.7 * costs)
    assert np.array_equal(env.unwrapped.compute_terminated(achieved, achieved, infos), np.ones(len(steps), bool))


def test_observation_does_not_depend_on_the_goal() -> None:
    env = gym.make("RedundantAvoidGoal-v0")
    pins = {"q0": np.zeros(6), "centers": np.array([[5.0, 5.0]])}
    first, _ = env.reset(seed=0, options={**pins, "goal": np.array([3.0, 4.0])})
    second, _ = env.reset(seed=0, options={**pins, "goal": np.array([-6.0, 2.0])})
    np.testing.assert_array_equal(first["observation"], second["observation"])
    assert not np.array_equal(first["desired_goal"], second["desired_goal"])
    np.testing.assert_allclose(first["achieved_goal"], [0.0, 12.0], atol=1e-5)


@pytest.mark.parametrize("kwargs", [{"action_mode": "residual"}, {"link_features": True},
                                    {"obstacle_side_features": True}, {"reward_type": "shaped"},
                                    {"collision_cost": -1.0}])
def test_bad_settings_are_refused(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        RedundantAvoidGoalEnv(**kwargs)


@pytest.mark.parametrize("achieved, desired", [(np.zeros(2), np.zeros(3)), (np.zeros((4, 2)), np.zeros((3, 2))),
                                               (np.array([np.nan, 0.0]), np.zeros(2)), ("ab", np.zeros(2))])
def test_bad_goals_are_refused(achieved: object, desired: object) -> None:
    env = RedundantAvoidGoalEnv()
    with pytest.raises(ValueError):
        env.compute_reward(achieved, desired, {})


def test_bad_info_is_refused() -> None:
    env = RedundantAvoidGoalEnv()
    with pytest.raises(ValueError, match="info"):
        env.compute_reward(np.zeros((3, 2)), np.zeros((3, 2)), [1, 2, 3])
    with pytest.raises(ValueError, match="cost"):
        env.compute_reward(np.zeros((3, 2)), np.zeros((3, 2)), {"cost": np.zeros(4)})


@pytest.mark.parametrize("autoreset_mode", ["NextStep", "SameStep"])
def test_vector_env_matches_the_single_env(autoreset_mode: str) -> None:
    venv = gym.make_vec("RedundantAvoidGoalLevel1-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        action_mode="end_effector", autoreset_mode=autoreset_mode, reward_type="dense")
    singles = [gym.make("RedundantAvoidGoalLevel1-v0", action_mode="end_effector", reward_type="dense")
               for _ in range(3)]
    obs_v, _ = venv.reset(seed=20)
    assert venv.observation_space.contains(obs_v)
    for i, env in enumerate(singles):
        obs, _ = env.reset(seed=20 + i)
        for key in obs:
            np.testing.assert_allclose(obs[key], obs_v[key][i], atol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(40):  # long enough for episodes to end (random steps of 0.5 reach some goals rarely: truncation
        actions = rng.uniform(-1, 1, (3, 2))  # is not needed; the comparison stops at the first end)
        obs_v, reward_v, terminated_v, truncated_v, infos = venv.step(actions)
        if np.any(terminated_v | truncated_v):
            if autoreset_mode == "SameStep":
                assert set(infos["final_obs"]) == {"observation", "achieved_goal", "desired_goal"}
            break
        for i, env in enumerate(singles):
            obs, reward, *_ = env.step(actions[i])
            np.testing.assert_allclose(obs["observation"], obs_v["observation"][i], atol=1e-6)
            np.testing.assert_allclose(obs["achieved_goal"], obs_v["achieved_goal"][i], atol=1e-5)
            assert np.isclose(reward, reward_v[i], atol=1e-5)
    np.testing.assert_allclose(venv.unwrapped.compute_reward(obs_v["achieved_goal"], obs_v["desired_goal"], {}),
                               -np.linalg.norm(obs_v["achieved_goal"] - obs_v["desired_goal"], axis=1), rtol=1e-6)


def test_sac_with_her_replay_buffer_trains() -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    import torch

    torch.set_num_threads(1)
    env = gym.make("RedundantAvoidGoal-v0", action_mode="end_effector", max_episode_steps=50)
    model = sb3.SAC("MultiInputPolicy", env, replay_buffer_class=sb3.HerReplayBuffer,
                    replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
                    learning_starts=100, batch_size=32, policy_kwargs={"net_arch": [32, 32]}, seed=0)
    model.learn(300)
    assert model.num_timesteps == 300 and model.replay_buffer.size() > 0
    # The relabelled rewards the buffer samples are the env's goal function of the stored goals.
    batch = model.replay_buffer.sample(64, env=None)
    recomputed = env.unwrapped.compute_reward(batch.next_observations["achieved_goal"].numpy(),
                                              batch.next_observations["desired_goal"].numpy(), {})
    cost_free = recomputed.reshape(-1) - batch.rewards.numpy().reshape(-1)
    assert np.all((np.abs(cost_free) < 1e-6) | (np.abs(cost_free - 1.0) < 1e-6))  # 1.0: a collision's cost
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
