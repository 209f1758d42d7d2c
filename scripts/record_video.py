"""Record episodes of ``RedundantAvoid-v0`` as MP4 (libx264, yuv420p) and small GIFs; runs headless.

Examples::

    python scripts/record_video.py --scenario moving_crossing --policy baseline --out videos/
    python scripts/record_video.py --scenario random --policy random --episodes 3 --seed 7
    python scripts/record_video.py --scenario moving --policy runs/ppo/model.zip --action-mode residual
    # the README GIFs:
    python scripts/record_video.py --scenario all --policy baseline --out docs/gifs --no-mp4 --name "{scenario}"

``--policy`` is ``baseline`` (the analytic null-space controller, :class:`agents.NullSpacePolicy`), ``random``
(uniform actions) or the path of a Stable-Baselines3 model ``.zip``. For a model, a ``vecnormalize.pkl`` next to it
is loaded and used to normalize observations, and a ``config.json`` or ``args.json`` next to it sets the env's
``action_mode`` (and ``n_obstacles``/``residual_scale``/… if it holds them, at top level or under ``env_kwargs``);
without one, ``--action-mode`` must match the model's training.

Files are named ``--name`` (default ``{scenario}_{policy}_ep{episode}``) + ``.mp4``/``.gif``, episode ``k`` counting
from 0 and using seed ``--seed + k``. gymnasium's ``RecordVideo`` needs moviepy, so frames are written with
imageio-ffmpeg and Pillow directly.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import redundant_avoid_env  # noqa: F401  (registers RedundantAvoid-v0)
from agents.baseline import NullSpacePolicy
from redundant_avoid_env.scenarios import NAMED_SCENARIOS, SCENARIO_NAMES
from redundant_avoid_env.task import ACTION_MODES

ENV_ID = "RedundantAvoid-v0"
DEFAULT_NAME = "{scenario}_{policy}_ep{episode}"
#: Env arguments a model's config file may fix (the scenario and render mode always come from the command line).
#: (Not obstacle_speed_range: a model may be trained on faster obstacles than the episodes it is shown on.)
MODEL_ENV_KEYS = ("action_mode", "n_obstacles", "residual_scale", "residual_gate", "link_features", "max_joint_speed",
                  "obstacle_radius", "goal_tolerance", "controller")
CONFIG_FILES = ("config.json", "args.json")
GIF_LAST_FRAME_MS = 1500

Action = NDArray[np.float32]
Act = Callable[[NDArray[np.float32]], Action]


# ----------------------------------------------------------------------------------------------------------
# Policies
# ----------------------------------------------------------------------------------------------------------


@dataclass
class PolicySpec:
    """What ``--policy`` names, resolved before the env is made: its file-name tag and the env it needs."""

    kind: str  # "baseline", "random" or "model"
    name: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None


def read_model_config(model_path: Path) -> dict[str, Any]:
    """The env arguments recorded next to a saved model (``config.json`` or ``args.json``), or ``{}``."""
    from agents.training import find_config

    run_config = find_config(model_path)  # next to the model, or one folder up (checkpoints/, best/)
    candidates = [model_path.parent / name for name in CONFIG_FILES] + ([run_config] if run_config else [])
    for config_path in candidates:
        if not config_path.is_file():
            continue
        try:
            config = json.loads(config_path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{config_path} is not valid JSON ({exc}); fix or remove it") from None
        if not isinstance(config, dict):
            raise ValueError(f"{config_path} must hold a JSON object, got {type(config).__name__}")
        nested = config.get("env_kwargs") if isinstance(config.get("env_kwargs"), dict) else {}
        merged = {**{k: v for k, v in config.items() if k in MODEL_ENV_KEYS}, **nested}
        kwargs = {k: v for k, v in merged.items() if k in MODEL_ENV_KEYS and v is not None}
        if "obstacle_speed_range" in kwargs:
            kwargs["obstacle_speed_range"] = tuple(kwargs["obstacle_speed_range"])
        kwargs["_config_file"] = str(config_path)
        return kwargs
    return {}


def resolve_policy(policy: str, action_mode: str | None) -> PolicySpec:
    """Turn ``--policy`` and ``--action-mode`` into a :class:`PolicySpec` (``ValueError`` with a fix if invalid)."""
    mode = action_mode or "joint_velocity"
    if policy in ("baseline", "random"):
        return PolicySpec(policy, policy, {"action_mode": mode})
    path = Path(policy)
    if path.suffix != ".zip":
        raise ValueError(f"--policy must be 'baseline', 'random' or the path of an SB3 model .zip, got {policy!r}")
    if not path.is_file():
        raise ValueError(f"--policy: no model file at {path}; give the path of a model saved with model.save()")
    config = read_model_config(path)
    config_file = config.pop("_config_file", None)
    if "action_mode" in config:
        if config["action_mode"] not in ACTION_MODES:
            raise ValueError(f"{config_file}: action_mode must be one of {ACTION_MODES}, got {config['action_mode']!r}")
        if action_mode is not None and action_mode != config["action_mode"]:
            warnings.warn(f"--action-mode {action_mode} ignored: the model was trained with action_mode="
                          f"{config['action_mode']} ({config_file})", stacklevel=2)
    else:
        config["action_mode"] = mode
    return PolicySpec("model", path.stem, config, path)


def build_policy(spec: PolicySpec, env: gym.Env, seed: int) -> Act:
    """The function observation -> action for ``spec``, acting in ``env``."""
    if spec.kind == "baseline":
        baseline = NullSpacePolicy(env)
        return lambda obs: baseline.predict(obs, deterministic=True)[0]
    if spec.kind == "random":
        space = env.action_space
        space.seed(seed)
        return lambda obs: np.asarray(space.sample(), dtype=np.float32)
    return _load_model(spec, env)


def _load_model(spec: PolicySpec, env: gym.Env) -> Act:
    from agents.training import load_policy

    assert spec.path is not None
    # load_policy finds the VecNormalize statistics (vecnormalize.pkl, or a checkpoint's own) and freezes them.
    model, normalizer, _ = load_policy(spec.path)
    model_shape = getattr(model.observation_space, "shape", None)
    if model_shape != env.observation_space.shape:
        raise ValueError(
            f"the model expects observations of shape {model_shape} but the env gives "
            f"{env.observation_space.shape} (action_mode={spec.env_kwargs['action_mode']!r}, n_obstacles="
            f"{spec.env_kwargs.get('n_obstacles', 1)}); pass the --action-mode the model was trained with or put "
            f"a config.json with its env arguments next to {spec.path.name}"
        )

    def act(obs: NDArray[np.float32]) -> Action:
        model_obs = normalizer.normalize_obs(obs) if normalizer is not None else obs
        action, _ = model.predict(model_obs, deterministic=True)
        return np.asarray(action, dtype=np.float32)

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
    """``RedundantAvoid-v0`` for ``scenario`` (``rgb_array`` rendering if ``render``)."""
    return gym.make(ENV_ID, scenario=scenario, render_mode="rgb_array" if render else None,
                    max_episode_steps=max_steps, **(env_kwargs or {}))


def run_episode(env: gym.Env, act: Act, seed: int, render: bool = True) -> EpisodeRecord:
    """Run one episode from ``reset(seed=seed)``; with ``render``, keep every frame (the start included)."""
    obs, info = env.reset(seed=seed)
    scenario = str(info["scenario"])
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
    spec: PolicySpec,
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
    """Run ``episodes`` episodes of ``scenario`` under ``spec`` and write their videos into ``out_dir``."""
    env = make_env(scenario, spec.env_kwargs, render=mp4 or gif, max_steps=max_steps)
    results = []
    try:
        act = build_policy(spec, env, seed)
        for episode in range(episodes):
            result = run_episode(env, act, seed + episode, render=mp4 or gif)
            stem = output_stem(name, scenario, spec.name, episode, seed + episode)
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


# ----------------------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------------------


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", nargs="+", default=["moving_crossing"], metavar="NAME",
                        help=f"one or more of {', '.join(SCENARIO_NAMES)}, or 'all' (every named scenario)")
    parser.add_argument("--policy", default="baseline", help="baseline, random, or the path of an SB3 model .zip")
    parser.add_argument("--out", type=Path, default=Path("videos"), help="output folder (created)")
    parser.add_argument("--action-mode", choices=ACTION_MODES, default=None,
                        help="env action mode (default joint_velocity; a model's config.json overrides it)")
    parser.add_argument("--n-obstacles", type=int, default=None, help="obstacle slots (default: env's, 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of episode 0; episode k uses seed + k")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--fps", type=int, default=20)
    parser.add_argument("--max-steps", type=int, default=None, help="truncate episodes (default: the env's 200)")
    parser.add_argument("--gif", action=argparse.BooleanOptionalAction, default=True, help="write a GIF")
    parser.add_argument("--mp4", action=argparse.BooleanOptionalAction, default=True, help="write an MP4")
    parser.add_argument("--gif-size", type=int, default=300, help="GIF size in pixels")
    parser.add_argument("--gif-every", type=int, default=2, help="keep every k-th frame in the GIF")
    parser.add_argument("--name", default=DEFAULT_NAME,
                        help="file name template without extension; fields {scenario} {policy} {episode} {seed}")
    args = parser.parse_args(argv)
    scenarios = list(NAMED_SCENARIOS) if args.scenario == ["all"] else args.scenario
    unknown = [s for s in scenarios if s not in SCENARIO_NAMES]
    if unknown:
        parser.error(f"unknown scenario(s) {unknown}; choose from {', '.join(SCENARIO_NAMES)} or 'all'")
    args.scenario = scenarios
    for option in ("episodes", "fps", "gif_size", "gif_every"):
        if getattr(args, option) < 1:
            parser.error(f"--{option.replace('_', '-')} must be >= 1, got {getattr(args, option)}")
    if args.max_steps is not None and args.max_steps < 1:
        parser.error(f"--max-steps must be >= 1, got {args.max_steps}")
    if not (args.mp4 or args.gif):
        parser.error("--no-mp4 and --no-gif together would write nothing")
    try:
        args.spec = resolve_policy(args.policy, args.action_mode)
        output_stem(args.name, "s", "p", 0, 0)
    except ValueError as exc:
        parser.error(str(exc))
    if args.n_obstacles is not None:
        args.spec.env_kwargs.setdefault("n_obstacles", args.n_obstacles)
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    for scenario in args.scenario:
        try:
            record(scenario, args.spec, args.out, seed=args.seed, episodes=args.episodes, fps=args.fps, mp4=args.mp4,
                   gif=args.gif, gif_size=args.gif_size, gif_every=args.gif_every, name=args.name,
                   max_steps=args.max_steps)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
