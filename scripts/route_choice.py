"""Distil the choice of route into a network (agents/training/route_choice.py): label rounds, then the fit.

    # round 0: the expert (a search over the route options by controller rollouts) acts and labels
    python scripts/route_choice.py collect --out runs/choice/r0.npz --seed 1000 --steps 600
    python scripts/route_choice.py fit --data runs/choice/r0.npz --out runs/choice/net0
    # a DAgger round: the network chooses (the expert in a fraction beta of the episodes), the expert labels
    python scripts/route_choice.py collect --out runs/choice/r1.npz --seed 2000 --learner runs/choice/net0 --beta 0.2
    python scripts/route_choice.py fit --data runs/choice/r0.npz runs/choice/r1.npz --out models/level1_route_choice
    # the same network with the shield executing its choice, or checking its top 3 options at each episode's start
    python scripts/route_choice.py shield --model models/level1_route_choice --margin 0.1 --n-commands 16 \
        --out models/level1_route_choice_shielded
    python scripts/route_choice.py filter --model models/level1_route_choice --top-k 3 --out runs/choice/filtered
    # labels for a shield-executed network: the shield executes the visits and the labelling rollouts too
    python scripts/route_choice.py collect --env-id RedundantAvoidLevel3-v0 --out runs/choice3/r0.npz \
        --shield-margin 0.1 --shield-commands 16
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time


def collect(args: argparse.Namespace) -> None:
    from agents.policies.model_files import load_mlp_policy
    from agents.policies.route_choice import ViaPoints
    from agents.training.route_choice import collect_route_choices, command_shield

    learner = load_mlp_policy(args.learner) if args.learner else None
    continuation = load_mlp_policy(args.continuation) if args.continuation else None
    settings = ViaPoints(tuple(args.margins), args.switch_radius, args.inputs, tuple(args.angles))
    shield = command_shield(args.shield_margin, args.shield_commands)
    data, record = collect_route_choices(args.env_id, args.seed, args.n_envs, args.steps, args.label_every, learner,
                                         args.beta, settings, args.workers, shield, continuation, args.hold)
    data.save(args.out, {**record, "learner_path": args.learner, "continuation_path": args.continuation})
    print(json.dumps(record))


def fit(args: argparse.Namespace) -> None:
    import torch

    from agents.policies.route_choice import ViaPoints
    from agents.training.route_choice import fit_route_choice, level_config, load_choice_data, save_route_choice_model

    torch.set_num_threads(1)
    data = load_choice_data(args.data)
    started = time.time()
    settings = ViaPoints(tuple(args.margins), args.switch_radius, args.inputs, tuple(args.angles))
    policy, record = fit_route_choice(data, level_config(args.env_id), settings, tuple(args.hidden), args.epochs,
                                      args.seed, mirror=not args.no_mirror, weight_decay=args.weight_decay,
                                      speed_weight=args.speed_weight)
    record["fit_seconds"] = round(time.time() - started, 1)
    command = "python scripts/route_choice.py " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    save_route_choice_model(args.out, policy, settings, args.env_id, "scripts/route_choice.py",
                            {"command": command, "fit": record, "data": [str(p) for p in args.data],
                             "seed": args.seed})
    print(json.dumps(record))


def diagnose(args: argparse.Namespace) -> None:
    from agents.training.route_choice import command_shield, diagnose_model

    shield = command_shield(args.shield_margin, args.shield_commands)
    print(json.dumps(diagnose_model(args.model, args.env_id, args.episodes, args.seed, args.label_every,
                                    args.workers, shield), indent=1))


def derive(args: argparse.Namespace) -> None:
    from agents.training.route_choice import filtered_route_choice_model, shielded_route_choice_model

    command = "python scripts/route_choice.py " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    if args.command == "filter":
        folder = filtered_route_choice_model(args.model, args.out, args.top_k, args.fallback, command)
        print(f"wrote {folder}: {args.model} checking its top {args.top_k} options (fallback {args.fallback})")
        return
    settings = {"margin": args.margin, "n_commands": args.n_commands}
    folder = shielded_route_choice_model(args.model, args.out, settings, command)
    print(f"wrote {folder}: {args.model} with the shield ({settings}) executing its choice")


def main(argv: list[str] | None = None) -> None:
    from agents.policies.route_choice import FILTER_FALLBACKS, INPUTS, ViaPoints

    defaults = ViaPoints()
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("collect", "fit"):
        p = sub.add_parser(name)
        p.add_argument("--env-id", default="RedundantAvoidLevel1-v0")
        p.add_argument("--out", required=True, help="collect: the .npz file; fit: the model folder")
        p.add_argument("--margins", type=float, nargs="+", default=list(defaults.margins),
                       help="clearances of the side via-points from the blocking obstacle's rim")
        p.add_argument("--angles", type=float, nargs="+", default=list(defaults.angles),
                       help="the side via-points' angles from the obstacle-goal direction, degrees in (0, 180)")
        p.add_argument("--switch-radius", type=float, default=defaults.switch_radius)
        p.add_argument("--inputs", choices=INPUTS, default=defaults.inputs, help="what the network reads")
        p.add_argument("--seed", type=int, default=0)
    c = sub.choices["collect"]
    c.add_argument("--n-envs", type=int, default=64)
    c.add_argument("--steps", type=int, default=600, help="vector env steps (each row restarts as it ends)")
    c.add_argument("--label-every", type=int, default=5, help="label every k-th visited state of a row")
    c.add_argument("--learner", default=None, help="a fitted model folder: a DAgger round")
    c.add_argument("--beta", type=float, default=0.2, help="with --learner: share of episodes the expert acts")
    c.add_argument("--workers", type=int, default=2, help="labelling processes")
    c.add_argument("--shield-margin", type=float, default=None,
                   help="the shield executes every command (visits and labelling rollouts) at this margin; "
                        "default: the controller's commands as they are")
    c.add_argument("--shield-commands", type=int, default=16, help="with --shield-margin: its candidate commands")
    c.add_argument("--continuation", default=None,
                   help="a fitted model folder: label its own option values (each option held --hold steps, then "
                        "it re-chooses every step) instead of committed rollouts")
    c.add_argument("--hold", type=int, default=10, help="with --continuation: steps each option is held (>= 1)")
    f = sub.choices["fit"]
    f.add_argument("--data", nargs="+", required=True)
    f.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    f.add_argument("--epochs", type=int, default=60)
    f.add_argument("--weight-decay", type=float, default=0.0, help="Adam's weight decay")
    f.add_argument("--no-mirror", action="store_true", help="no mirrored copies of the labelled states")
    f.add_argument("--speed-weight", type=float, default=1.0,
                   help="how much a working option's speed counts beside its working, in [0, 1] (1: as labelled)")
    g = sub.add_parser("diagnose", help="where a fitted chooser loses (the first episode of each sub-env)")
    g.add_argument("--model", required=True, help="a route_choice model folder (its options are read from it)")
    g.add_argument("--env-id", default="RedundantAvoidLevel1-v0")
    g.add_argument("--episodes", type=int, default=1000, help="one per sub-env (row i seeded seed + i)")
    g.add_argument("--seed", type=int, default=7_000_000, help="a seed used for nothing else")
    g.add_argument("--label-every", type=int, default=5)
    g.add_argument("--workers", type=int, default=2, help="labelling processes")
    g.add_argument("--shield-margin", type=float, default=None, help="the shield's margin (default: its own)")
    g.add_argument("--shield-commands", type=int, default=16, help="with --shield-margin: its candidate commands")
    s = sub.add_parser("shield", help="a fitted model with the shield executing its choice (no training)")
    t = sub.add_parser("filter", help="a fitted model with test-time filtering (agents/policies/route_filter.py)")
    for p in (s, t):
        p.add_argument("--model", required=True, help="a route_choice model folder")
        p.add_argument("--out", required=True, help="the new model folder")
    s.add_argument("--margin", type=float, default=0.1, help="the shield's clearance margin (world units)")
    s.add_argument("--n-commands", type=int, default=16, help="the shield's candidate commands (8-1024)")
    t.add_argument("--top-k", type=int, default=3, help="options checked by rollout at an episode's start")
    t.add_argument("--fallback", choices=FILTER_FALLBACKS, default="network", help="when none of them works")
    args = parser.parse_args(argv)
    try:
        {"collect": collect, "fit": fit, "shield": derive, "filter": derive, "diagnose": diagnose}[args.command](args)
    except ValueError as error:
        parser.error(str(error))


if __name__ == "__main__":
    main()
