#!/usr/bin/env python
"""The report's Figures 1-6: distance of the end-effector from the goal vs frame, one curve per lambda value.

    python scripts/plot_distance.py [--out docs/figures] [--frames 100]

writes ``fig1_free.png`` … ``fig6_failure.png``. Solid curves: the report-faithful controller
``ControllerConfig.report(alpha)`` (constant ``λ = α``, named scenarios: obstacle radius 0.5, trigger 1.2 from
the centre) for the report's alpha values; dashed black curve: this project's default controller
``ControllerConfig()`` (smooth ``λ``). A red ``x`` marks every frame at which the arm is in collision (exact
segment clearance < 0); the dotted line is the goal tolerance 0.1.

The trace is a run of the task core that :func:`redundant_avoid_env.evaluation.rollout_strict` runs
(:func:`~redundant_avoid_env.evaluation.protocol_task`: command from the present joint positions, ``q += q̇``, then
the obstacles move, bouncing like in the env), but it never stops at the goal: the report's animations ran all 100
frames.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from redundant_avoid_env.arm import PlanarArm  # noqa: E402
from redundant_avoid_env.config import EnvConfig  # noqa: E402
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController  # noqa: E402
from redundant_avoid_env.evaluation import protocol_task  # noqa: E402
from redundant_avoid_env.obstacles import keepout_radii  # noqa: E402
from redundant_avoid_env.scenarios import NAMED_SCENARIOS, REPORT_FRAMES, Instance  # noqa: E402

# The env's rule: keep-out radius min(radius + base_keepout, start distance), moving obstacles only.
BASE_KEEPOUT = EnvConfig.base_keepout
GOAL_TOLERANCE = 0.1


@dataclass(frozen=True)
class Figure:
    number: int
    scenario: str
    alphas: tuple[float, ...]
    caption: str


FIGURES = (
    Figure(1, "free", (1.0,), "no obstacle"),
    Figure(2, "arm_blocked", (1.0, 0.5, 0.05), "stationary obstacle blocking the arm"),
    Figure(3, "on_path", (1.0, 0.5, 0.05), "stationary obstacle in the EE path"),
    Figure(4, "moving", (3.0, 1.0, 0.5), "moving obstacle not crossing the EE path"),
    Figure(5, "moving_crossing", (2.0, 1.0, 0.5), "moving obstacle crossing the EE path"),
    Figure(6, "failure", (1.0, 0.5, 0.05), "failure scenario"),
)


@dataclass
class Trace:
    """Per frame ``0 … frames``: end-effector distance from the goal and the arm's minimum segment clearance."""

    distance: np.ndarray
    clearance: np.ndarray

    @property
    def collided(self) -> np.ndarray:
        return self.clearance < 0


def trace(arm: PlanarArm, config: ControllerConfig, instance: Instance, frames: int = REPORT_FRAMES) -> Trace:
    """Step one (unbatched) instance for ``frames`` frames and record the trace, frame 0 included."""
    batch = Instance(instance.q0[None], instance.goal[None], instance.centers[None], instance.velocities[None],
                     instance.radii[None])
    keepout = keepout_radii(batch.centers, batch.radii, BASE_KEEPOUT)
    task = protocol_task(arm, NullSpaceController(arm, config), batch, GOAL_TOLERANCE, "segments", keepout)
    distance = np.empty(frames + 1)
    clearance = np.empty(frames + 1)
    distance[0], clearance[0] = task.goal_distance[0], task.min_clearance[0]
    no_action = np.zeros((1, arm.n_joints))
    for frame in range(1, frames + 1):
        task.step(no_action)
        distance[frame], clearance[frame] = task.goal_distance[0], task.min_clearance[0]
    return Trace(distance, clearance)


def plot_figure(arm: PlanarArm, figure: Figure, out: Path, frames: int) -> tuple[Path, list[str]]:
    instance = NAMED_SCENARIOS[figure.scenario]
    fig, ax = plt.subplots(figsize=(7.0, 4.4), dpi=120)
    frame_axis = np.arange(frames + 1)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    notes = []
    curves = [(f"report controller, α = {alpha:g}", ControllerConfig.report(alpha), dict(color=colors[i], lw=1.8))
              for i, alpha in enumerate(figure.alphas)]
    curves.append(("our default controller (smooth λ)", ControllerConfig(), dict(color="black", lw=1.4, ls="--")))
    collision_labelled = False
    for label, config, style in curves:
        t = trace(arm, config, instance, frames)
        n_hits = int(np.sum(t.collided))
        reached = np.flatnonzero(t.distance < GOAL_TOLERANCE)
        first = int(reached[0]) if reached.size else None
        suffix = f" — {n_hits} frames in collision" if n_hits else ""
        ax.plot(frame_axis, t.distance, label=label + suffix, **style)
        if n_hits:
            ax.plot(frame_axis[t.collided], t.distance[t.collided], "x", color="red", ms=5, mew=1.2,
                    label=None if collision_labelled else "in collision (clearance < 0)")
            collision_labelled = True
        notes.append(f"{label}: final distance {t.distance[-1]:.3f}, goal first reached at frame {first}, "
                     f"min clearance {np.min(t.clearance):.3f}, {n_hits} frames in collision")
    ax.axhline(GOAL_TOLERANCE, color="grey", lw=0.8, ls=":", label=f"goal tolerance {GOAL_TOLERANCE:g}")
    ax.set_xlim(0, frames)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("Frame")
    ax.set_ylabel("Distance of end-effector from goal")
    ax.set_title(f"Figure {figure.number}: {figure.caption} ({figure.scenario})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"fig{figure.number}_{figure.scenario}.png"
    fig.savefig(path)
    plt.close(fig)
    return path, notes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="The report's Figures 1-6 (EE distance from goal vs frame).")
    parser.add_argument("--out", type=Path, default=Path("docs/figures"), help="output folder")
    parser.add_argument("--frames", type=int, default=REPORT_FRAMES, help="frames per run (the report: 100)")
    args = parser.parse_args(argv)
    if args.frames <= 0:
        parser.error(f"--frames must be a positive integer, got {args.frames}")
    arm = PlanarArm()
    for figure in FIGURES:
        path, notes = plot_figure(arm, figure, args.out, args.frames)
        print(path)
        for note in notes:
            print(f"  {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
