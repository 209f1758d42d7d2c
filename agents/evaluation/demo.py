"""The demo (``scripts/demo.py``, ``redundant-avoid demo``): the project's headline in well under a minute.

The baseline (the analytic null-space controller), the GTSAM planner and the best learned policy of each task
run the same two episodes: the report's ``failure`` scenario, where the controller stalls in front of the
obstacle, and one level-1 episode (``RedundantAvoidLevel1-v0``, seed 5: an obstacle in the way) where it stalls
too. Each episode gives one video, the three policies side by side, and one line of the table.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from agents.evaluation.video import EpisodeRecord, make_env, run_episode, single_act, write_gif, write_mp4
from agents.policies.registry import resolve_policy


@dataclass(frozen=True)
class DemoEpisode:
    """One episode of the demo: a scenario (or level id), its seed and the policies shown, left to right."""

    name: str
    scenario: str
    seed: int
    policies: tuple[tuple[str, str], ...]  # (caption, policy spec)
    max_steps: int | None = None  # None: the registered time limit


#: ``failure`` runs the report's budget of 100 steps, the level its registered 200.
#: The best learned policy of level 0 is ``models/residual_ppo`` (the only level-0 model that matches the
#: baseline); of level 1, ``models/level1_direct_shield`` (direct PPO through the safety shield, 88.95 % held out).
EPISODES = (
    DemoEpisode("failure", "failure", 0, (("baseline (controller)", "baseline"), ("planner", "planner"),
                                          ("learned: residual_ppo", "models/residual_ppo")), max_steps=100),
    DemoEpisode("level1_seed5", "RedundantAvoidLevel1-v0", 5,
                (("baseline (controller)", "baseline"), ("planner", "planner"),
                 ("learned: level1_direct_shield", "models/level1_direct_shield"))),
)


#: The checkout's shipped models (the demo runs from any folder; a wheel install has no models/).
CHECKOUT = Path(__file__).resolve().parents[2]


def policy_path(spec: str) -> str:
    """A ``models/NAME`` spec as the checkout's folder when it is not there relative to the working folder."""
    if spec.startswith("models/") and not Path(spec).exists() and (CHECKOUT / spec).exists():
        return str(CHECKOUT / spec)
    return spec


def caption_band(width: int, text: str) -> NDArray[np.uint8]:
    """A white band ``(28, width, 3)`` holding ``text``, put above a panel (the renderer's own text stays visible)."""
    from PIL import Image, ImageDraw

    band = Image.new("RGB", (width, 28), (255, 255, 255))
    ImageDraw.Draw(band).text((8, 5), text, fill=(0, 0, 0), font_size=16)
    return np.asarray(band)


def half_size(frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """``frame`` at half its size, each pixel the mean of a 2 x 2 block (a box filter: cheap, no aliasing)."""
    h, w = frame.shape[0] // 2 * 2, frame.shape[1] // 2 * 2
    blocks = frame[:h, :w].reshape(h // 2, 2, w // 2, 2, -1).astype(np.uint16)
    return (blocks.sum(axis=(1, 3)) // 4).astype(np.uint8)


def side_by_side(runs: Sequence[tuple[str, EpisodeRecord]]) -> list[NDArray[np.uint8]]:
    """One frame per step of the longest episode, panels at half size; an ended episode holds its last frame."""
    n = max(len(record.frames) for _, record in runs)
    columns = []
    for text, record in runs:
        small = [half_size(f) for f in record.frames]
        band = caption_band(small[0].shape[1], text)
        panels = [np.concatenate((band, f), axis=0) for f in small]
        columns.append(panels + [panels[-1]] * (n - len(panels)))
    return [np.concatenate(frames, axis=1) for frames in zip(*columns, strict=True)]


def outcome(record: EpisodeRecord) -> str:
    """A table cell: reached in how many steps, or why not."""
    if record.success:
        return f"reached in {record.steps} steps, clearance {record.min_clearance:.2f}"
    if record.collided:
        return f"collided ({record.steps} steps)"
    return f"not reached in {record.steps} steps"


def run_demo(out: Path | None, episodes: Sequence[DemoEpisode] = EPISODES, fps: int = 20,
             gif: bool = True) -> tuple[str, list[Path]]:
    """Run the demo's episodes; write a video of each into ``out`` (none if ``out`` is None).

    Returns the Markdown table (one line per episode) and the files written.
    """
    lines = ["| episode | baseline (controller) | planner | best learned policy of the task |", "|---|---|---|---|"]
    files: list[Path] = []
    for episode in episodes:
        runs = []
        for text, spec in episode.policies:
            policy = resolve_policy(policy_path(spec), episode.seed)
            env = make_env(episode.scenario, policy.env_kwargs, render=out is not None, max_steps=episode.max_steps)
            try:
                runs.append((text, run_episode(env, single_act(policy, env), episode.seed, render=out is not None)))
            finally:
                env.close()
        cells = [outcome(record) for _, record in runs]
        cells[-1] = f"`{episode.policies[-1][1]}`: {cells[-1]}"
        lines.append(f"| {episode.name} | " + " | ".join(cells) + " |")
        if out is not None:
            frames = side_by_side(runs)
            files.append(write_mp4(frames, out / f"demo_{episode.name}.mp4", fps))
            if gif:
                files.append(write_gif(frames, out / f"demo_{episode.name}.gif", fps, size=frames[0].shape[1], every=2))
    return "\n".join(lines), files


def demo_main(argv: Sequence[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="redundant-avoid demo",
        description="The baseline (analytic null-space controller), the GTSAM planner and the best learned policy "
                    "side by side on the report's failure scenario and on a level-1 episode: one video each "
                    "(MP4 and GIF) and a one-line-per-episode table.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("videos"), help="folder of the video files (created)")
    parser.add_argument("--video", action=argparse.BooleanOptionalAction, default=True,
                        help="write the videos (--no-video: the table only)")
    parser.add_argument("--gif", action=argparse.BooleanOptionalAction, default=True,
                        help="write a GIF beside each MP4")
    parser.add_argument("--fps", type=int, default=20, help="frames per second of the videos")
    args = parser.parse_args(argv)
    if args.fps < 1:
        parser.error(f"--fps must be >= 1, got {args.fps}")
    start = time.perf_counter()
    table, files = run_demo(args.out if args.video else None, fps=args.fps, gif=args.gif)
    print(table)
    print()
    for path in files:
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0
