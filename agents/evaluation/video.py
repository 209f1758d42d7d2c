"""Episodes of ``RedundantAvoid-v0`` as MP4 (libx264, yuv420p) and small GIFs, headless (``record-video``).

Policies come from the one resolver (:func:`agents.policies.registry.resolve_policy`): every registered name and every
policy folder works here as in the evaluation. Files are named ``name`` (default
``{scenario}_{policy}_ep{episode}``) + ``.mp4``/``.gif``, episode ``k`` using seed ``seed + k``. gymnasium's
``RecordVideo`` needs moviepy, so frames are written with imageio-ffmpeg and Pillow directly.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import redundant_avoid_env  # noqa: F401  (registers RedundantAvoid-v0)
from agents.policies.registry import ResolvedPolicy
from redundant_avoid_env import ENV_ID, LEVELS
from redundant_avoid_env.config import scenario_name

__all__ = ["DEFAULT_NAME", "EpisodeRecord", "make_env", "output_stem", "record", "run_episode", "write_gif",
           "write_mp4"]

DEFAULT_NAME = "{scenario}_{policy}_ep{episode}"
GIF_LAST_FRAME_MS = 1500

Action = NDArray[np.float32]
Act = Callable[[NDArray[np.float32]], Action]


def single_act(policy: ResolvedPolicy, env: gym.Env) -> Act:
    """The policy built for ``env``, acting on one observation at a time."""
    predict = policy.build(env)

    def act(obs: NDArray[np.float32]) -> Action:
        return np.asarray(predict(np.asarray(obs)[None]), dtype=np.float32).reshape(-1)

    if hasattr(predict, "episode_start"):
        act.episode_start = predict.episode_start  # type: ignore[attr-defined]
    return act


# ----------------------------------------------------------------------------------------------------------
# Episodes
# ----------------------------------------------------------------------------------------------------------


@dataclass
class EpisodeRecord:
    """Outcome of one episode, and its frames if it was rendered."""

    scenario: str
    seed: int
    steps: int
    success: bool
    goal_reached: bool
    collided: bool
    min_clearance: float
    path_length: float
    total_reward: float
    frames: list[NDArray[np.uint8]] = field(default_factory=list, repr=False)

    @property
    def steps_to_goal(self) -> int | None:
        return self.steps if self.goal_reached else None


def make_env(scenario: str, env_kwargs: dict[str, Any] | None = None, render: bool = True,
             max_steps: int | None = None) -> gym.Env:
    """``RedundantAvoid-v0`` for ``scenario``, or the registered level ``scenario`` names (e.g.
    ``RedundantAvoidLevel1-v0``, its own arguments and time limit); ``rgb_array`` rendering if ``render``."""
    render_mode = "rgb_array" if render else None
    if scenario in LEVELS:
        return gym.make(scenario, render_mode=render_mode, max_episode_steps=max_steps, **(env_kwargs or {}))
    return gym.make(ENV_ID, scenario=scenario, render_mode=render_mode, max_episode_steps=max_steps,
                    **(env_kwargs or {}))


def run_episode(env: gym.Env, act: Act, seed: int, render: bool = True) -> EpisodeRecord:
    """Run one episode from ``reset(seed=seed)``; with ``render``, keep every frame (the start included)."""
    obs, info = env.reset(seed=seed)
    if hasattr(act, "episode_start"):
        act.episode_start(np.ones(1, dtype=bool))
    scenario = scenario_name(info["scenario"])  # (info holds its integer code)
    frames = [env.render()] if render else []
    steps, total_reward = 0, 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        steps += 1
        total_reward += float(reward)
        if render:
            frames.append(env.render())
        if terminated or truncated:
            break
    return EpisodeRecord(
        scenario=scenario,
        seed=seed,
        steps=steps,
        success=bool(info["is_success"]),
        goal_reached=bool(info["goal_reached"]),
        collided=bool(info["collided"]),
        min_clearance=float(info["episode_min_clearance"]),
        path_length=float(info["path_length"]),
        total_reward=total_reward,
        frames=frames,
    )


# ----------------------------------------------------------------------------------------------------------
# Writers
# ----------------------------------------------------------------------------------------------------------


def write_mp4(frames: Sequence[NDArray[np.uint8]], path: Path, fps: int = 20) -> Path:
    """H.264 (libx264, yuv420p: plays in browsers and on GitHub) of ``frames`` ``(H, W, 3)`` uint8."""
    import imageio_ffmpeg

    if not frames:
        raise ValueError("no frames to write")
    height, width = frames[0].shape[:2]
    if height % 2 or width % 2:
        raise ValueError(f"yuv420p needs even frame sizes, got {width}x{height}")
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(
        str(path), (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=2,
        quality=7, ffmpeg_log_level="error",
    )
    writer.send(None)  # start the generator
    for frame in frames:
        writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
    writer.close()
    return path


def write_gif(frames: Sequence[NDArray[np.uint8]], path: Path, fps: int = 20, size: int = 300, every: int = 2,
              colors: int = 128) -> Path:
    """A small looping GIF: every ``every``-th frame (and the last, held longer), ``size`` px on the long side,
    one shared ``colors``-colour palette without dithering (the renderer's flat colours compress well)."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to write")
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    picked = list(frames[::every])
    if (len(frames) - 1) % every:
        picked.append(frames[-1])
    height, width = picked[0].shape[:2]
    scale = size / max(height, width)
    target = (max(1, round(width * scale)), max(1, round(height * scale)))
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)).resize(target, Image.Resampling.LANCZOS) for f in picked]
    # One palette from a few frames spread over the episode, so that colours appearing late or briefly
    # (trail, collision tint) are in it too.
    chosen = sorted({round(i) for i in np.linspace(0, len(images) - 1, min(len(images), 6))})
    sample = Image.new("RGB", (target[0], len(chosen) * target[1]))
    for row, index in enumerate(chosen):
        sample.paste(images[index], (0, row * target[1]))
    palette = sample.quantize(colors=colors, method=Image.Quantize.MEDIANCUT)
    paletted = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    frame_ms = max(20, round(1000 * every / fps))
    durations = [frame_ms] * (len(paletted) - 1) + [max(frame_ms, GIF_LAST_FRAME_MS)]
    path.parent.mkdir(parents=True, exist_ok=True)
    paletted[0].save(path, save_all=True, append_images=paletted[1:], duration=durations, loop=0, optimize=True,
                     disposal=1)
    return path


def output_stem(template: str, scenario: str, policy: str, episode: int, seed: int) -> str:
    try:
        return template.format(scenario=scenario, policy=policy, episode=episode, seed=seed)
    except (KeyError, IndexError, ValueError) as exc:
        raise ValueError(f"--name {template!r} may only use {{scenario}}, {{policy}}, {{episode}}, {{seed}} ({exc})"
                         ) from None


def record(
    scenario: str,
    policy: ResolvedPolicy,
    out_dir: Path,
    seed: int = 0,
    episodes: int = 1,
    fps: int = 20,
    mp4: bool = True,
    gif: bool = True,
    gif_size: int = 300,
    gif_every: int = 2,
    name: str = DEFAULT_NAME,
    max_steps: int | None = None,
    verbose: bool = True,
) -> list[tuple[EpisodeRecord, list[Path]]]:
    """Run ``episodes`` episodes of ``scenario`` under ``policy`` and write their videos into ``out_dir``."""
    env = make_env(scenario, policy.env_kwargs, render=mp4 or gif, max_steps=max_steps)
    results = []
    try:
        act = single_act(policy, env)
        for episode in range(episodes):
            result = run_episode(env, act, seed + episode, render=mp4 or gif)
            stem = output_stem(name, scenario, policy.name, episode, seed + episode)
            paths = []
            if mp4:
                paths.append(write_mp4(result.frames, out_dir / f"{stem}.mp4", fps))
            if gif:
                paths.append(write_gif(result.frames, out_dir / f"{stem}.gif", fps, gif_size, gif_every))
            if verbose:
                files = ", ".join(f"{p} ({p.stat().st_size / 1e6:.2f} MB)" for p in paths) or "no files"
                print(f"{scenario} ep{episode} seed={seed + episode}: steps={result.steps} success={result.success} "
                      f"collided={result.collided} min_clearance={result.min_clearance:.3f} -> {files}")
            result.frames = []  # free the memory; the files hold them
            results.append((result, paths))
    finally:
        env.close()
    return results


