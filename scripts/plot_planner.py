"""Figures of the planner on the report's ``failure`` scenario.

    python scripts/plot_planner.py --out-gif docs/gifs/planner_failure.gif \
        --out-plot docs/figures/planner_failure_trajectory.png

* the GIF: the planner's episode (left) beside the null-space controller's (right), 100 frames each;
* the plot: the planned end-effector path and joint angles against what the env executed, with the
  controller's stalled path for comparison.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import redundant_avoid_env  # noqa: F401
from agents.policies.planner import ENV_KWARGS, make_planner_policy
from redundant_avoid_env.arm import joint_positions_batch
from redundant_avoid_env.scenarios import NAMED_SCENARIOS, REPORT_FRAMES


def run(scenario: str, planner: bool, frames: int = REPORT_FRAMES, render: bool = True):
    """Frames, executed joints ``(steps + 1, n)`` and the policy (or ``None``) of one episode."""
    policy, kwargs = make_planner_policy(seed=0) if planner else (None, dict(ENV_KWARGS))
    env = gym.make("RedundantAvoid-v0", scenario=scenario, render_mode="rgb_array" if render else None, **kwargs)
    obs, _ = env.reset(seed=0)
    images = [env.render()] if render else []
    qs = [env.unwrapped.task.q[0].copy()]
    for _ in range(frames):
        action = policy(obs[None])[0] if policy is not None else np.zeros(6, dtype=np.float32)
        obs, _, terminated, _, info = env.step(action)
        qs.append(env.unwrapped.task.q[0].copy())
        if render:
            images.append(env.render())
        if terminated:
            break
    env.close()
    return images, np.unwrap(np.array(qs), axis=0), policy, info  # the env wraps angles; the plan does not


def caption(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    band = Image.new("RGB", (frame.shape[1], 40), (255, 255, 255))
    ImageDraw.Draw(band).text((12, 8), text, fill=(0, 0, 0), font_size=24)
    return np.concatenate((np.asarray(band), frame), axis=0)  # above the frame: the renderer's text stays visible


def write_side_by_side(path: Path) -> None:
    from agents.evaluation.video import write_gif

    left, _, _, left_info = run("failure", planner=True)
    right, _, _, right_info = run("failure", planner=False)
    n = max(len(left), len(right))
    left = left + [left[-1]] * (n - len(left))
    right = right + [right[-1]] * (n - len(right))
    frames = [np.concatenate((caption(a, "planner (factor graph)"), caption(b, "null-space controller")), axis=1)
              for a, b in zip(left, right, strict=True)]
    write_gif(frames, path, size=900)
    print(f"{path}: planner success={left_info['is_success']} in {len(set(map(id, left)))} frames; "
          f"controller success={right_info['is_success']}, final goal distance {right_info['goal_distance']:.2f}")


def plot_trajectory(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run("failure", planner=True, render=False)  # warm-up: numba cache load and first-call costs
    _, executed, policy, info = run("failure", planner=True, render=False)
    _, controller, _, _ = run("failure", planner=False, render=False)
    plan = policy.history[0][0]
    inst = NAMED_SCENARIOS["failure"]
    lengths = np.full(6, 2.0)
    planned_ee = joint_positions_batch(plan.steps, lengths)[:, -1]
    executed_ee = joint_positions_batch(executed, lengths)[:, -1]
    controller_ee = joint_positions_batch(controller, lengths)[:, -1]

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5.2), gridspec_kw={"width_ratios": [1, 1.3]})
    ax.add_patch(plt.Circle(tuple(inst.centers[0]), inst.radii[0], color="tab:blue", alpha=0.5, label="obstacle"))
    ax.plot(*planned_ee.T, "-", color="tab:green", lw=3, alpha=0.5, label="planned end-effector path")
    ax.plot(*executed_ee.T, "--", color="black", lw=1.2, label="executed (planner policy)")
    ax.plot(*controller_ee.T, ":", color="tab:red", lw=1.5, label="null-space controller (stalls)")
    for q, style in ((plan.steps[0], "0.6"), (plan.steps[-1], "tab:green")):
        arm = joint_positions_batch(q[None], lengths)[0]
        ax.plot(*arm.T, "-o", color=style, ms=3, lw=1)
    ax.plot(*inst.goal, "r*", ms=14, label="goal")
    ax.plot(0, 0, "ks", ms=6)
    ax.set_aspect("equal")
    ax.set_xlim(-13, 13)
    ax.set_ylim(-13, 13)
    ax.grid(alpha=0.3)
    ax.set_title("failure scenario: end-effector paths")
    ax.legend(loc="lower left", fontsize=8)

    steps = np.arange(plan.steps.shape[0])
    colors = plt.cm.viridis(np.linspace(0, 0.9, 6))
    for j in range(6):
        bx.plot(steps, np.rad2deg(plan.steps[:, j]), "-", color=colors[j], lw=3, alpha=0.4)
        bx.plot(np.arange(executed.shape[0]), np.rad2deg(executed[:, j]), "--", color=colors[j], lw=1.2,
                label=f"q{j}")
    bx.set_xlabel("env step")
    bx.set_ylabel("joint angle (deg)")
    bx.set_title(f"joints: planned (thick) vs executed (dashed); plan {1000 * plan.solve_time:.0f} ms, "
                 f"min clearance {plan.min_clearance:.2f}", fontsize=10)
    bx.grid(alpha=0.3)
    bx.legend(ncol=3, fontsize=8, loc="best")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    deviation = np.max(np.abs(executed[: plan.steps.shape[0]] - plan.steps[: executed.shape[0]]))
    print(f"{path}: executed {executed.shape[0] - 1} steps, success={info['is_success']}, "
          f"max |executed - planned| = {deviation:.2e} rad")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out-gif", type=Path, default=Path("docs/gifs/planner_failure.gif"))
    parser.add_argument("--out-plot", type=Path, default=Path("docs/figures/planner_failure_trajectory.png"))
    args = parser.parse_args(argv)
    plot_trajectory(args.out_plot)
    write_side_by_side(args.out_gif)


if __name__ == "__main__":
    main()
