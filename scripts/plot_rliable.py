#!/usr/bin/env python
"""Learning curves of recipes over seeds: IQM and stratified-bootstrap 95 % intervals (rliable).

    python scripts/plot_rliable.py --recipe "end_effector PPO=runs/ee_ppo/seed0,runs/ee_ppo/seed1,runs/ee_ppo/seed2" \\
        --metric success_rate --out docs/figures/level0_direct_iqm.png --json docs/figures/level0_direct_iqm.json

Each run folder's ``learning_curve.csv`` holds its periodic evaluations on a fixed episode set (validation seed).
A front end of :mod:`agents.evaluation.curves`.
"""

from __future__ import annotations

import argparse

from agents.evaluation.curves import METRICS, iqm_curves, plot_iqm_curves, read_runs, write_summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--recipe", action="append", required=True, metavar="NAME=RUN,RUN,...",
                        help="a recipe's name and its run folders (one per seed); repeatable")
    parser.add_argument("--metric", choices=METRICS, default="success_rate")
    parser.add_argument("--out", required=True, help="PNG to write")
    parser.add_argument("--json", default=None, help="also write the curves as JSON here")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap resamples (default 2000)")
    parser.add_argument("--title", default="")
    parser.add_argument("--ymax", type=float, default=1.0, help="top of the axis (default 1; in (0, 1])")
    args = parser.parse_args()
    runs, steps, scores = {}, {}, {}
    for item in args.recipe:
        name, sep, folders = item.partition("=")
        if not sep or not folders:
            parser.error(f"--recipe must be NAME=RUN,RUN,..., got {item!r}")
        runs[name] = folders.split(",")
        steps[name], scores[name] = read_runs(runs[name], args.metric)
    points, intervals = iqm_curves(scores, reps=args.reps)
    try:
        figure = plot_iqm_curves(steps, points, intervals, args.out, args.metric.replace("_", " "), args.title,
                                 args.ymax)
    except ValueError as error:
        parser.error(str(error))
    print(f"wrote {figure}")
    for name in points:
        print(f"{name}: {len(runs[name])} runs; last step {steps[name][-1]}: IQM {points[name][-1]:.3f} "
              f"[{intervals[name][0][-1]:.3f}, {intervals[name][1][-1]:.3f}]")
    if args.json:
        print(f"wrote {write_summary(args.json, steps, points, intervals, runs, args.metric)}")


if __name__ == "__main__":
    main()
