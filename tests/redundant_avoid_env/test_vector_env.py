"""RedundantAvoidVectorEnv and the SB3 adapter: each autoreset mode against Gymnasium's SyncVectorEnv over the same
seeded single envs, Gymnasium's vector wrappers, seeding, partial resets, rendering, other arms, SB3."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers import vector as vector_wrappers
from helpers_info import assert_same_info

from redundant_avoid_env.config import EnvConfig
from redundant_avoid_env.sb3 import RedundantAvoidSB3VecEnv
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

ENV_ID = "RedundantAvoid-v0"
N_ENVS = 4
STEPS = 130
EPISODE_STEPS = 40  # short episodes: every sub-env goes through several autoresets
INFO_KEYS = ("is_success", "goal_reached", "is_collision", "cost", "n_collisions", "collided", "min_clearance",
             "episode_min_clearance", "goal_distance", "path_length", "critical_link", "lambda", "reward_progress",
             "reward_success", "reward_collision", "reward_action", "reward_smoothness", "reward_proximity")
MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED)
CASES = [
    {"action_mode": "residual"},
    {"action_mode": "joint_velocity"},
    {"action_mode": "residual", "n_obstacles": 2, "scenario": "random"},
    {"action_mode": "residual", "scenario": "moving_crossing"},  # terminations (goal reached) before truncation
    {"action_mode": "residual", "scenario": "random_report"},
    {"action_mode": "residual", "link_lengths": (3.0,) * 4, "n_obstacles": 2},
    {"action_mode": "joint_velocity", "link_lengths": (1.5,) * 8},
]


def make_vec(mode: AutoresetMode | None = None, num_envs: int = N_ENVS, **kwargs: Any) -> gym.vector.VectorEnv:
    """Ours, through ``make_vec``'s vector entry point (``autoreset_mode`` as a keyword argument)."""
    if mode is not None:
        kwargs["autoreset_mode"] = mode
    return gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


def make_sync(mode: AutoresetMode, num_envs: int = N_ENVS, **kwargs: Any) -> gym.vector.VectorEnv:
    """Gymnasium's SyncVectorEnv over single ``RedundantAvoid-v0`` envs."""
    return gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": mode}, **kwargs)


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
@pytest.mark.parametrize("kwargs", CASES)
def test_each_autoreset_mode_matches_sync_vector_env(roll_vector_env: Any, mode: AutoresetMode, kwargs: dict) -> None:
    ours = make_vec(mode, max_episode_steps=EPISODE_STEPS, **kwargs)
    theirs = make_sync(mode, max_episode_steps=EPISODE_STEPS, **kwargs)
    assert isinstance(ours.unwrapped, RedundantAvoidVectorEnv)
    assert ours.metadata["autoreset_mode"] == mode == theirs.metadata["autoreset_mode"]
    n = ours.single_action_space.shape[0]
    assert n == len(kwargs.get("link_lengths", (2.0,) * 6))
    scale = 0.3 if kwargs["action_mode"] == "residual" else 1.0
    actions = (scale * np.random.default_rng(1).uniform(-1, 1, (STEPS, N_ENVS, n))).astype(np.float32)
    a, b = roll_vector_env(ours, actions, 10), roll_vector_env(theirs, actions, 10)
    np.testing.assert_allclose(a[0][0], b[0][0], atol=1e-9)
    episodes = 0
    for t, (x, y) in enumerate(zip(a[1:], b[1:], strict=True)):
        obs, reward, terminated, truncated, info = x[:5]
        np.testing.assert_array_equal(terminated, y[2], err_msg=f"step {t}")
        np.testing.assert_array_equal(truncated, y[3], err_msg=f"step {t}")
        np.testing.assert_allclose(reward, y[1], atol=1e-9, err_msg=f"step {t}")
        np.testing.assert_allclose(obs, y[0], atol=1e-9, err_msg=f"step {t}")
        their_info = y[4]
        # Key for key, masks and zeros under them included (a sub-env restarting reports its reset info).
        assert_same_info(info, their_info, f"step {t}")
        stepped = info.get("_is_success", np.zeros(N_ENVS, bool))  # absent where every sub-env restarted
        if mode == AutoresetMode.NEXT_STEP and t > 0:
            np.testing.assert_array_equal(stepped, ~(a[t][2] | a[t][3]))  # restarted now
        if mode == AutoresetMode.SAME_STEP:
            np.testing.assert_array_equal(stepped, ~(terminated | truncated))
        done = terminated | truncated
        episodes += int(done.sum())
        if mode == AutoresetMode.DISABLED and np.any(done):
            (mask, reset_obs), (_, their_reset_obs) = x[5], y[5]
            np.testing.assert_allclose(reset_obs[mask], their_reset_obs[mask], atol=1e-9)
    assert episodes >= 2 * N_ENVS  # the test went through autoresets
    if kwargs.get("scenario") == "moving_crossing":
        assert any(np.any(x[2]) for x in a[1:])  # and through terminations


def test_default_mode_is_gymnasiums_next_step_and_modes_are_per_instance() -> None:
    venv = make_vec()
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    same = make_vec("SameStep")  # the mode's value as a string
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert make_vec().metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP  # not shared through the class
    assert RedundantAvoidVectorEnv(2, autoreset_mode="DISABLED").metadata["autoreset_mode"] == AutoresetMode.DISABLED
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        RedundantAvoidVectorEnv(2, autoreset_mode="sometimes")
    # The spec records the mode: make_vec(spec) builds the same env again.
    again = gym.make_vec(same.spec)
    assert again.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP


def test_vector_kwargs_are_refused_by_gymnasium_for_any_vector_entry_point() -> None:
    # Why autoreset_mode is a keyword argument of make_vec here: Gymnasium (1.2.2 and 1.4) gives a vector entry
    # point only make_vec's keyword arguments. If this starts to pass, vector_kwargs can be supported too.
    with pytest.raises(gym.error.Error, match="vector_kwargs"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                     vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP})


def test_next_step_restarts_on_the_following_step() -> None:
    venv = RedundantAvoidVectorEnv(num_envs=2, max_episode_steps=3, action_mode="residual")
    venv.reset(seed=0)
    zeros = np.zeros((2, 6), np.float32)
    for _ in range(2):
        venv.step(zeros)
    last_obs, _, terminated, truncated, _ = venv.step(zeros)
    assert truncated.all() and not terminated.any()
    np.testing.assert_array_equal(last_obs, venv.task.observe())  # still the last state
    first_obs, reward, terminated, truncated, info = venv.step(np.ones((2, 6), np.float32))  # action ignored
    assert np.all(reward == 0) and not terminated.any() and not truncated.any()
    # Every sub-env restarted: only the reset info's keys, as SyncVectorEnv gives them.
    assert "_is_success" not in info and info["_infeasible_draws"].all() and info["_goal_distance"].all()
    assert np.all(venv.task.elapsed == 0)
    twin = RedundantAvoidVectorEnv(num_envs=2, max_episode_steps=3, action_mode="residual")
    twin.reset(seed=0)
    twin.reset()  # the second episode of each sub-env's stream
    np.testing.assert_array_equal(first_obs, twin.task.observe())


def test_disabled_mode_refuses_to_step_a_finished_sub_env() -> None:
    venv = RedundantAvoidVectorEnv(num_envs=2, max_episode_steps=2, autoreset_mode=AutoresetMode.DISABLED)
    venv.reset(seed=0)
    zeros = np.zeros((2, 6), np.float32)
    venv.step(zeros)
    _, _, _, truncated, _ = venv.step(zeros)
    assert truncated.all()
    q = venv.task.q.copy()
    with pytest.raises(gym.error.ResetNeeded, match="reset_mask"):
        venv.step(zeros)
    np.testing.assert_array_equal(venv.task.q, q)  # the refused step changed nothing
    venv.reset(options={"reset_mask": np.array([True, False])})
    with pytest.raises(gym.error.ResetNeeded, match=r"\[1\]"):
        venv.step(zeros)
    venv.reset(options={"reset_mask": np.array([False, True])})
    venv.step(zeros)


@pytest.mark.parametrize("wrap", [
    pytest.param(lambda env: vector_wrappers.NormalizeObservation(env), id="NormalizeObservation"),
    pytest.param(lambda env: vector_wrappers.FlattenObservation(env), id="FlattenObservation"),
    pytest.param(lambda env: vector_wrappers.TransformObservation(env, lambda obs: 2.0 * obs),
                 id="TransformObservation"),
    pytest.param(lambda env: vector_wrappers.RecordEpisodeStatistics(env), id="RecordEpisodeStatistics"),
])
def test_gymnasium_vector_wrappers_run_on_the_default_mode(wrap: Any) -> None:
    raw = make_vec(max_episode_steps=EPISODE_STEPS, action_mode="residual")
    wrapped = wrap(make_vec(max_episode_steps=EPISODE_STEPS, action_mode="residual"))
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (90, N_ENVS, 6)).astype(np.float32)
    obs, _ = wrapped.reset(seed=3)
    raw_obs, _ = raw.reset(seed=3)
    assert obs.shape == raw_obs.shape
    ended, lengths, length, restarting = 0, [], np.zeros(N_ENVS, dtype=int), np.zeros(N_ENVS, dtype=bool)
    for action in actions:
        obs, reward, terminated, truncated, info = wrapped.step(action)
        raw_obs, raw_reward, raw_terminated, raw_truncated, _ = raw.step(action)
        length = np.where(restarting, 0, length + 1)  # a NEXT_STEP restart is no step of an episode
        restarting = raw_terminated | raw_truncated
        lengths += length[restarting].tolist()
        assert np.all(np.isfinite(obs)) and obs.shape == raw_obs.shape
        np.testing.assert_array_equal(reward, raw_reward)  # the wrappers change observations only
        np.testing.assert_array_equal(terminated | truncated, raw_terminated | raw_truncated)
        ended += int(np.sum(terminated | truncated))
        if isinstance(wrapped, vector_wrappers.TransformObservation):
            np.testing.assert_array_equal(obs, 2.0 * raw_obs)
        if isinstance(wrapped, vector_wrappers.RecordEpisodeStatistics) and np.any(info.get("_episode", False)):
            assert np.all(info["episode"]["l"][info["_episode"]] <= EPISODE_STEPS)
    assert ended >= N_ENVS
    if isinstance(wrapped, vector_wrappers.RecordEpisodeStatistics):
        assert list(wrapped.length_queue) == lengths and max(lengths) <= EPISODE_STEPS


def test_bad_actions_raise_and_leave_the_batch_untouched(make_vector_env: Any) -> None:
    venv = make_vector_env(2, action_mode="residual")
    twin = make_vector_env(2, action_mode="residual")
    venv.reset(seed=0)
    twin.reset(seed=0)
    n = venv.single_action_space.shape[0]
    for bad in (np.zeros((3, n)), np.full((2, n), np.nan), np.full((2, n), np.inf), np.zeros((2, n + 1))):
        with pytest.raises(ValueError, match="action"):
            venv.step(bad)
    action = np.full((2, n), 0.2, np.float32)
    np.testing.assert_array_equal(venv.step(action)[0], twin.step(action)[0])


def test_partial_reset_and_per_env_options(make_vector_env: Any) -> None:
    venv = make_vector_env(3, action_mode="residual")
    venv.reset(seed=0, options={"env_options": [{"scenario": "free"}, None, {"scenario": "on_path"}]})
    np.testing.assert_allclose(venv.task.centers[0, 0], [20.0, 20.0])
    np.testing.assert_allclose(venv.task.centers[2, 0], [2.0, -5.0])
    zeros = np.zeros((3, venv.single_action_space.shape[0]), np.float32)
    for _ in range(5):
        venv.step(zeros)
    before = venv.task.q.copy()
    venv.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(venv.task.q[[0, 2]], before[[0, 2]])
    assert venv.task.elapsed[1] == 0 and venv.task.elapsed[0] == 5
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([True, False])})


def test_a_config_builds_the_same_vector_env(make_vector_env: Any) -> None:
    config = EnvConfig(action_mode="residual", n_obstacles=2, link_lengths=(3.0,) * 4)
    a = make_vector_env(3, config=config)
    b = make_vector_env(3, **config.to_kwargs())
    assert a.config == b.config == config and a.single_observation_space == b.single_observation_space
    actions = np.random.default_rng(0).uniform(-1, 1, (20, 3, 4)).astype(np.float32)
    a.reset(seed=1)
    b.reset(seed=1)
    for action in actions:
        np.testing.assert_array_equal(a.step(action)[0], b.step(action)[0])


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_render_chosen_sub_envs(make_vector_env: Any, mode: AutoresetMode) -> None:
    venv = make_vector_env(3, render_mode="rgb_array", render_env_indices=(0, 2), autoreset_mode=mode,
                           max_episode_steps=2)
    venv.reset(seed=0)
    for _ in range(3):  # through an autoreset
        venv.step(np.zeros((3, 6), np.float32))
        frames = venv.render()
        assert len(frames) == 2 and all(f.shape == (600, 600, 3) and f.dtype == np.uint8 for f in frames)
        assert not np.array_equal(frames[0], frames[1])  # different episodes
    with pytest.raises(ValueError, match="render_env_indices"):
        RedundantAvoidVectorEnv(num_envs=2, render_mode="rgb_array", render_env_indices=(5,))


@pytest.mark.parametrize("link_lengths", [(2.0,) * 6, (3.0,) * 4])
def test_sb3_adapter_reports_terminal_observations_and_truncation(link_lengths: tuple) -> None:
    venv = RedundantAvoidSB3VecEnv(num_envs=4, action_mode="joint_velocity", max_episode_steps=7,
                                   link_lengths=link_lengths)
    assert venv.venv.autoreset_mode == AutoresetMode.SAME_STEP  # SB3's semantics, whatever the default
    n = len(link_lengths)
    assert venv.action_space.shape == (n,)
    venv.seed(3)
    obs = venv.reset()
    assert obs.shape == (4, venv.observation_space.shape[0])
    single = gym.make(ENV_ID, action_mode="joint_velocity", link_lengths=link_lengths)
    single_obs, _ = single.reset(seed=3)
    np.testing.assert_array_equal(obs[0], single_obs)
    for _ in range(7):
        obs, rewards, dones, infos = venv.step(np.zeros((4, n), np.float32))
        single_obs, *_ = single.step(np.zeros(n, np.float32))
        assert rewards.dtype == np.float32 and len(infos) == 4
    assert dones.all()  # the 7-step limit
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        # The returned observation already starts the next episode; the last one of the old is kept apart.
        assert not np.array_equal(info["terminal_observation"], obs[i])
        assert info["terminal_observation"].shape == obs.shape[1:]
    np.testing.assert_array_equal(infos[0]["terminal_observation"], single_obs)
    np.testing.assert_array_equal(obs[0], single.reset()[0])
    assert "is_success" in infos[0] and "episode_min_clearance" in infos[0]


def test_sb3_adapter_needs_same_step() -> None:
    with pytest.raises(ValueError, match="SAME_STEP"):
        RedundantAvoidSB3VecEnv(vector_env=RedundantAvoidVectorEnv(num_envs=2))
    with pytest.raises(ValueError, match="autoreset_mode"):
        RedundantAvoidSB3VecEnv(num_envs=2, autoreset_mode=AutoresetMode.NEXT_STEP)
    wrapped = RedundantAvoidVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP)
    assert RedundantAvoidSB3VecEnv(vector_env=wrapped).num_envs == 2


def test_sb3_ppo_trains_on_the_adapter() -> None:
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    torch.set_num_threads(1)
    venv = VecMonitor(RedundantAvoidSB3VecEnv(num_envs=4, action_mode="residual"), info_keywords=("is_success",))
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps >= 256
