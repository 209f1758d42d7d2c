"""Standard video recorders on the env, after the README's set-up (moviepy comes with the ``video`` extra):
Gymnasium's ``RecordVideo`` on the single env and SB3's ``VecVideoRecorder`` on the SB3 adapter each write a real,
readable mp4 of the frames the env rendered. (Without moviepy both raise DependencyNotInstalled.)"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import imageio.v3 as iio
import numpy as np

import redundant_avoid_env  # noqa: F401


def read_video(path: Path) -> np.ndarray:
    return np.asarray(iio.imread(path))  # imageio-ffmpeg decodes every frame


def test_gymnasium_record_video_writes_mp4(tmp_path: Path) -> None:
    env = gym.make("RedundantAvoid-v0", action_mode="residual", scenario="moving_crossing", render_mode="rgb_array")
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda episode: episode == 0,
                                   name_prefix="arm")
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.zeros(6, np.float32))
        steps += 1
        done = terminated or truncated
    env.close()
    videos = sorted((tmp_path / "videos").glob("arm-episode-0.mp4"))
    assert videos, sorted(p.name for p in (tmp_path / "videos").iterdir())
    frames = read_video(videos[0])
    # One frame at reset plus one per step, 600x600 RGB, and the picture changes as the arm moves.
    assert frames.shape[1:] == (600, 600, 3)
    assert abs(frames.shape[0] - (steps + 1)) <= 1
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.5


def test_sb3_vec_video_recorder_writes_mp4(tmp_path: Path) -> None:
    from stable_baselines3.common.vec_env import VecVideoRecorder

    from redundant_avoid_env.sb3 import RedundantAvoidSB3VecEnv

    venv = RedundantAvoidSB3VecEnv(num_envs=2, action_mode="residual", render_mode="rgb_array")
    venv = VecVideoRecorder(venv, str(tmp_path / "videos"), record_video_trigger=lambda step: step == 0,
                            video_length=30, name_prefix="sb3")
    venv.seed(0)
    venv.reset()
    for _ in range(40):
        venv.step(np.zeros((2, 6), np.float32))
    venv.close()
    videos = sorted((tmp_path / "videos").glob("sb3-step-0-to-step-30.mp4"))
    assert videos, sorted(p.name for p in (tmp_path / "videos").iterdir())
    frames = read_video(videos[0])
    assert frames.shape[1:] == (600, 600, 3) and abs(frames.shape[0] - 31) <= 1
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.5
