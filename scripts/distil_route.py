"""Distil the planner's route into a network (agents/training/route_distillation.py): label rounds, then the fit.

    # round 0: the planner's route executed by the shield labels the states it visits (2 processes, 900 s each)
    python scripts/distil_route.py collect --out runs/route/r0 --seed 100000 --seconds 900 --noise 0.3
    # a DAgger round: the network acts, the planner (replanned from each state) labels every 3rd state of a row
    python scripts/distil_route.py collect --out runs/route/r1 --seed 200000 --seconds 780 --learner runs/route/net0 \
        --beta 0.3 --noise 0.1
    python scripts/distil_route.py fit --data runs/route/r0 runs/route/r1 --out models/level1_route_distilled
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def collect(args: argparse.Namespace) -> None:
    from agents.policies.model_files import load_mlp_policy
    from agents.policies.route import RouteSettings
    from agents.training.route_distillation import collect_route_labels

    learner = load_mlp_policy(args.learner) if args.learner else None
    started = time.time()
    summary = collect_route_labels(args.out, args.env_id, args.seed, args.workers, args.n_envs,
                                   RouteSettings(args.lookahead, args.gain), learner, args.beta, args.noise,
                                   10**9, args.seconds, 5, args.label_every)
    print(json.dumps({"workers": summary, "wall_s": round(time.time() - started, 1)}))


def fit(args: argparse.Namespace) -> None:
    import torch

    from agents.policies.route import RouteExecutor
    from agents.training.route_distillation import (
        RouteData,
        fit_route_network,
        load_route_data,
        repace_labels,
        save_route_model,
    )

    torch.set_num_threads(1)
    parts, files = [], []
    for folder in args.data:
        found = sorted(glob.glob(str(Path(folder) / "worker*.npz")))
        if not found:
            raise SystemExit(f"error: no worker*.npz in {folder}")
        data = load_route_data(found)
        parts.append(repace_labels(data, args.lookahead) if folder in args.paced else data)
        files += found
    data = RouteData.concatenate(parts)
    started = time.time()
    policy, stats = fit_route_network(data, tuple(args.hidden), args.epochs, seed=args.seed)
    executor = RouteExecutor.from_dict({"lookahead": args.lookahead, "gain": args.gain})
    record = {"command": "python scripts/distil_route.py " + " ".join(sys.argv[1:]), "fit": stats,
              "fit_seconds": round(time.time() - started, 1), "data": [str(f) for f in files],
              "labelled_states": len(data), "seed": args.seed}
    save_route_model(args.out, policy, executor, args.env_id, "route distillation of the planner", record)
    print(json.dumps(record["fit"]), f"{record['fit_seconds']} s ->", args.out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("collect", "fit"):
        p = sub.add_parser(name)
        p.add_argument("--env-id", default="RedundantAvoidLevel1-v0")
        p.add_argument("--lookahead", type=int, default=4, help="env steps ahead of the route's waypoint")
        p.add_argument("--gain", type=float, default=1.0, help="the executor's proposal: clip(gain * route)")
        p.add_argument("--out", type=Path, required=True)
        p.add_argument("--seed", type=int, default=0)
    c = sub.choices["collect"]
    c.add_argument("--seconds", type=float, default=900.0, help="wall time per worker")
    c.add_argument("--workers", type=int, default=2)
    c.add_argument("--n-envs", type=int, default=8, help="sub-envs per worker")
    c.add_argument("--learner", default=None, help="a DAgger round's network (mlp-v1 folder)")
    c.add_argument("--beta", type=float, default=0.0, help="share of a DAgger round's episodes the planner drives")
    c.add_argument("--noise", type=float, default=0.0, help="std of Gaussian noise on half the rows' proposals")
    c.add_argument("--label-every", type=int, default=1, help="label a learner's row every k-th step")
    f = sub.choices["fit"]
    f.add_argument("--data", nargs="+", required=True, help="round folders of worker*.npz")
    f.add_argument("--paced", nargs="*", default=[], help="of --data: folders labelled with the paced definition")
    f.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    f.add_argument("--epochs", type=int, default=100)
    args = parser.parse_args(argv)
    try:
        (collect if args.command == "collect" else fit)(args)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
