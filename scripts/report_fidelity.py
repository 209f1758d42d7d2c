"""How the known facts about the report's notebook move Table 1 (the report controller, alpha 1.5, 5000 episodes).

    python scripts/report_fidelity.py --seeds 0 1 2 --markdown docs/figures/report_fidelity.md

Each row changes one reading (or all of them) and runs the same seeded Table-1 rollouts
(``sample_report_instances`` + ``rollout_report``); the first row is the package's own choice.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController
from redundant_avoid_env.evaluation import rollout_report
from redundant_avoid_env.scenarios import REPORT_COLLISION_DISTANCE, REPORT_TRIGGER_DISTANCE, sample_report_instances

#: name -> (sampling options, controller changes, frames judged)
VARIANTS = {
    "today: numpy randint (exclusive), 6 angles, exact step min(0.5, d), judged after 200 updates": ({}, {}, 200),
    "randint(-100, 100) inclusive": ({"inclusive_randint": True}, {}, 200),
    "7 angle entries drawn (the fictitious 7th)": ({"angle_entries": 7}, {}, 200),
    "judged at frame index 199 (after 199 updates)": ({}, {}, 199),
    "first of N = floor(d / 0.5) intermediate poses": ({}, {"ee_waypoints": "intermediate"}, 200),
    "first of N = d / 0.5 intermediate poses (unrounded)": ({}, {"ee_waypoints": "intermediate_unrounded"}, 200),
    "all of them (floor)": ({"inclusive_randint": True, "angle_entries": 7}, {"ee_waypoints": "intermediate"}, 199),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds of the episode sets")
    parser.add_argument("--episodes", type=int, default=5000, help="episodes per seed")
    parser.add_argument("--markdown", type=Path, default=None, help="also write the table here")
    args = parser.parse_args()
    arm = PlanarArm()
    base = ControllerConfig.report(1.5, trigger_distance=REPORT_TRIGGER_DISTANCE,
                                   obstacle_radius=REPORT_COLLISION_DISTANCE)
    lines = [f"Table 1 of the report controller (alpha 1.5), {args.episodes} episodes per seed, seeds {args.seeds}; "
             "report: 80.08 % success, 12.40 % collisions", "",
             "| reading | success % per seed | mean success % | mean collisions % | mean not reached, no collision % |",
             "|---|---|---:|---:|---:|"]
    for name, (sampling, changes, frames) in VARIANTS.items():
        controller = NullSpaceController(arm, base.with_(**changes))
        rows = []
        for seed in args.seeds:
            instances = sample_report_instances(np.random.default_rng(seed), args.episodes, **sampling)
            r = rollout_report(arm, controller, instances, frames=frames)
            rows.append((r.success.mean(), r.collided.mean(), (~r.collided & ~r.reached).mean()))
        success, collided, stalled = (100 * np.array(col) for col in zip(*rows, strict=True))
        lines.append(f"| {name} | {' / '.join(f'{x:.2f}' for x in success)} | {success.mean():.2f} | "
                     f"{collided.mean():.2f} | {stalled.mean():.2f} |")
        print(lines[-1], flush=True)
    if args.markdown is not None:
        args.markdown.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
