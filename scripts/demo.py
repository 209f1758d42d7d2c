"""Demo: the analytic null-space controller on every scenario of the report, a metrics table and one video.

    python scripts/demo.py                 # table on stdout, videos/moving_crossing_baseline_ep0.mp4 and .gif
    python scripts/demo.py --out /tmp/v    # elsewhere
    python scripts/demo.py --no-video      # table only

Each scenario runs once through ``RedundantAvoid-v0`` (deterministic: named scenarios ignore the seed) in
``residual`` mode with zero actions, which is the controller exactly; ``--action-mode joint_velocity`` runs
:class:`agents.NullSpacePolicy` on the observations instead (the same controller up to float32 rounding).
Episodes end at the goal or after 200 steps. Takes a few seconds on one CPU core, headless.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

try:
    import record_video
except ModuleNotFoundError:  # run as ``python -m scripts.demo`` from the repository root
    from scripts import record_video

from redundant_avoid_env.scenarios import NAMED_SCENARIOS
from redundant_avoid_env.task import ACTION_MODES

VIDEO_SCENARIO = "moving_crossing"
#: The report's name of each scenario, for the table.
REPORT_NAMES = {
    "free": "Scenario I (no obstacle in reach)",
    "arm_blocked": "Scenario II (obstacle at the arm)",
    "on_path": "Scenario III (obstacle on the path)",
    "moving": "Scenario IV, run 1 (moving)",
    "moving_crossing": "Scenario IV, run 2 (moving, crossing)",
    "failure": "failure case",
}


def metrics_table(results: Sequence[record_video.EpisodeRecord]) -> str:
    """Markdown table of episode outcomes."""
    lines = [
        "| scenario | report | success | collided | steps to goal | min clearance | path length |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        steps = str(r.steps_to_goal) if r.steps_to_goal is not None else f"not reached ({r.steps} steps)"
        lines.append(
            f"| {r.scenario} | {REPORT_NAMES.get(r.scenario, '')} | {'yes' if r.success else 'no'} | "
            f"{'yes' if r.collided else 'no'} | {steps} | {r.min_clearance:.3f} | {r.path_length:.2f} |"
        )
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("videos"), help="folder of the video files (created)")
    parser.add_argument("--action-mode", choices=ACTION_MODES, default="residual",
                        help="residual: zero actions; joint_velocity: NullSpacePolicy (default residual)")
    parser.add_argument("--video", action=argparse.BooleanOptionalAction, default=True,
                        help=f"write an MP4 and a GIF of {VIDEO_SCENARIO}")
    parser.add_argument("--fps", type=int, default=20)
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    start = time.perf_counter()
    spec = record_video.resolve_policy("baseline", args.action_mode)
    results = []
    video_files: list[Path] = []
    for scenario in NAMED_SCENARIOS:
        render = args.video and scenario == VIDEO_SCENARIO
        env = record_video.make_env(scenario, spec.env_kwargs, render=render)
        try:
            act = record_video.build_policy(spec, env, seed=0)
            result = record_video.run_episode(env, act, seed=0, render=render)
        finally:
            env.close()
        if render:
            stem = record_video.output_stem(record_video.DEFAULT_NAME, scenario, spec.name, 0, 0)
            video_files.append(record_video.write_mp4(result.frames, args.out / f"{stem}.mp4", args.fps))
            video_files.append(record_video.write_gif(result.frames, args.out / f"{stem}.gif", args.fps))
            result.frames = []
        results.append(result)

    print(f"Null-space controller ({args.action_mode} mode) on the report's scenarios:\n")
    print(metrics_table(results))
    print()
    for path in video_files:
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
