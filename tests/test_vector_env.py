"""RedundantAvoidVectorEnv and the SB3 adapter: equivalence with the single env, autoreset, seeding, rendering."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import redundant_avoid_env  # noqa: F401
from redundant_avoid_env.sb3 import RedundantAvoidSB3VecEnv
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

N_ENVS = 4
STEPS = 400
INFO_KEYS = ("is_success", "goal_reached", "is_collision", "cost", "n_collisions", "collided", "min_clearance",
             "episode_min_clearance", "goal_distance", "path_length", "critical_link", "lambda", "reward_progress",
             "reward_success", "reward_collision", "reward_action", "reward_smoothness", "reward_proximity")


def _make_vec(**kwargs):
    return gym.make_vec("RedundantAvoid-v0", num_envs=N_ENVS, vectorization_mode="vector_entry_point", **kwargs)


@pytest.mark.parametrize("kwargs", [
    {"action_mode": "residual"},
    {"action_mode": "joint_velocity"},
    {"action_mode": "residual", "n_obstacles": 2, "scenario": "random"},
    {"action_mode": "residual", "scenario": "moving_crossing"},
    {"action_mode": "residual", "scenario": "random_report"},
])
def test_sub_env_i_equals_a_single_env_seeded_s_plus_i(kwargs):
    venv = _make_vec(**kwargs)
    assert isinstance(venv.unwrapped, RedundantAvoidVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    rng = np.random.default_rng(1)
    scale = 0.3 if kwargs["action_mode"] == "residual" else 1.0
    actions = (scale * rng.uniform(-1, 1, (STEPS, N_ENVS, 6))).astype(np.float32)
    obs, _ = venv.reset(seed=10)
    record = [venv.step(actions[t]) for t in range(STEPS)]
    episodes = 0
    for i in range(N_ENVS):
        env = gym.make("RedundantAvoid-v0", **kwargs)
        single_obs, _ = env.reset(seed=10 + i)
        np.testing.assert_allclose(single_obs, obs[i], atol=1e-9)
        for t in range(STEPS):
            single_obs, reward, terminated, truncated, info = env.step(actions[t, i])
            vec_obs, vec_reward, vec_terminated, vec_truncated, vec_info = record[t]
            assert (terminated, truncated) == (vec_terminated[i], vec_truncated[i]), (i, t)
            assert reward == pytest.approx(vec_reward[i], abs=1e-9)
            for key in INFO_KEYS:
                assert info[key] == pytest.approx(vec_info[key][i], abs=1e-9), (key, i, t)
            if terminated or truncated:
                episodes += 1
                assert vec_info["_final_obs"][i]
                np.testing.assert_allclose(single_obs, vec_info["final_obs"][i], atol=1e-9)
                assert vec_info["final_info"]["is_success"][i] == info["is_success"]
                single_obs, _ = env.reset()
            np.testing.assert_allclose(single_obs, vec_obs[i], atol=1e-9)
    assert episodes >= N_ENVS  # the test went through resets


def test_bad_actions_raise_and_leave_the_batch_untouched():
    venv = RedundantAvoidVectorEnv(num_envs=2, action_mode="residual")
    twin = RedundantAvoidVectorEnv(num_envs=2, action_mode="residual")
    venv.reset(seed=0)
    twin.reset(seed=0)
    for bad in (np.zeros((3, 6)), np.full((2, 6), np.nan), np.full((2, 6), np.inf)):
        with pytest.raises(ValueError, match="action"):
            venv.step(bad)
    action = np.full((2, 6), 0.2, np.float32)
    np.testing.assert_array_equal(venv.step(action)[0], twin.step(action)[0])


def test_partial_reset_and_per_env_options():
    venv = RedundantAvoidVectorEnv(num_envs=3, action_mode="residual")
    obs, _ = venv.reset(seed=0, options={"env_options": [{"scenario": "free"}, None, {"scenario": "on_path"}]})
    np.testing.assert_allclose(venv.task.centers[0, 0], [20.0, 20.0])
    np.testing.assert_allclose(venv.task.centers[2, 0], [2.0, -5.0])
    for _ in range(5):
        venv.step(np.zeros((3, 6), np.float32))
    before = venv.task.q.copy()
    venv.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(venv.task.q[[0, 2]], before[[0, 2]])
    assert venv.task.elapsed[1] == 0 and venv.task.elapsed[0] == 5
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([True, False])})


def test_render_chosen_sub_envs():
    venv = RedundantAvoidVectorEnv(num_envs=3, render_mode="rgb_array", render_env_indices=(0, 2))
    venv.reset(seed=0)
    venv.step(np.zeros((3, 6), np.float32))
    frames = venv.render()
    assert len(frames) == 2 and all(f.shape == (600, 600, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])  # different episodes
    venv.close()
    with pytest.raises(ValueError, match="render_env_indices"):
        RedundantAvoidVectorEnv(num_envs=2, render_mode="rgb_array", render_env_indices=(5,))


def test_sb3_adapter_reports_terminal_observations_and_truncation():
    venv = RedundantAvoidSB3VecEnv(num_envs=4, action_mode="joint_velocity", max_episode_steps=7)
    venv.seed(3)
    obs = venv.reset()
    assert obs.shape == (4, venv.observation_space.shape[0])
    for _ in range(7):
        obs, rewards, dones, infos = venv.step(np.zeros((4, 6), np.float32))
        assert rewards.dtype == np.float32 and len(infos) == 4
    assert dones.all()  # the 7-step limit
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        # The returned observation already starts the next episode; the last one of the old is kept apart.
        assert not np.array_equal(info["terminal_observation"], obs[i])
        assert info["terminal_observation"].shape == obs.shape[1:]
    assert "is_success" in infos[0] and "episode_min_clearance" in infos[0]


def test_sb3_ppo_trains_on_the_adapter():
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    torch.set_num_threads(1)
    venv = VecMonitor(RedundantAvoidSB3VecEnv(num_envs=4, action_mode="residual"), info_keywords=("is_success",))
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps >= 256
