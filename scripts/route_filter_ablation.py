"""What test-time filtering owes to the network's ranking (agents/policies/route_filter.py), on seeded episodes.

    python scripts/route_filter_ablation.py --model models/level1_route_choice_filtered --episodes 1000 --seed 5000

The same network's options, executed by the env's controller, on the same episodes: the network alone (memoryless),
the filter checking its top 1 and top k (fallback: zero command), the same filter over an order that is not
learned (the shortest detour first: end-effector -> via-point -> goal), and every option checked (the search the
labels come from, with no network). Success and collisions with Wilson 95 % intervals, and the checking rollouts
per checked episode start.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="a route_choice model folder (filtered or not)")
    parser.add_argument("--env-id", default="RedundantAvoidLevel1-v0")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=5000, help="a validation seed (not the held-out 31337)")
    parser.add_argument("--top-k", type=int, default=3)
    parser.add_argument("--n-envs", type=int, default=50)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)

    from agents.evaluation.harness import evaluate
    from agents.policies.model_files import load_mlp_policy
    from agents.policies.registry import ResolvedPolicy
    from agents.policies.route_choice import ROUTE_CHOICE_ENV_KWARGS, RouteChoicePolicy, ViaPoints, goal_frame_inputs
    from agents.policies.route_filter import FilteredRouteChoicePolicy
    from redundant_avoid_env.config import config_of

    network = load_mlp_policy(args.model)
    settings = ViaPoints.from_dict(network.config["env_wrapper"]["route_choice"])
    made: list[FilteredRouteChoicePolicy] = []

    def detour(layout: object, link_lengths: np.ndarray) -> object:
        def scores(observations: np.ndarray) -> np.ndarray:  # the shortest end-effector -> via-point -> goal first
            _, _, goal, ee, centers, _, radii, active = goal_frame_inputs(layout, link_lengths, observations)
            vias = settings.vias(ee, goal, centers, radii, active)
            return -(np.linalg.norm(vias - ee[:, None], axis=2) + np.linalg.norm(goal[:, None] - vias, axis=2))
        return scores

    def filtered(top_k: int, learned: bool) -> ResolvedPolicy:
        # Not learned: the chooser reads the raw observation (inputs "observation"), from which the order is
        # computed; the options and their execution are the same.
        chosen = replace(settings, filter_top_k=top_k, filter_fallback="stop",
                         inputs=settings.inputs if learned else "observation")

        def build(env: object, seed: int) -> FilteredRouteChoicePolicy:
            config = config_of(env)
            scores = network if learned else detour(config.observation_layout, np.asarray(config.link_lengths))
            made.append(FilteredRouteChoicePolicy(env, scores, chosen))
            return made[-1]
        return ResolvedPolicy(f"filter top {top_k}", build, dict(ROUTE_CHOICE_ENV_KWARGS), kind="model")

    plain = ResolvedPolicy("network alone", lambda env, seed: RouteChoicePolicy(env, network, settings),
                           dict(ROUTE_CHOICE_ENV_KWARGS), kind="model")
    rows = [("the network alone (memoryless, no check)", plain),
            ("filter, the network's top 1", filtered(1, True)),
            (f"filter, the network's top {args.top_k}", filtered(args.top_k, True)),
            (f"filter, the shortest {args.top_k} detours (no network)", filtered(args.top_k, False)),
            (f"filter, all {settings.n_options} options (no network)", filtered(settings.n_options, False))]
    out = []
    print(f"{args.model} on {args.env_id}, {args.episodes} episodes, seed {args.seed}, the controller executing\n")
    print("| what chooses | success | 95 % interval | collisions | 95 % interval | rollouts per check |")
    print("|---|---|---|---|---|---|")
    for label, resolved in rows:
        made.clear()
        record = evaluate(resolved, args.episodes, args.seed, env_id=args.env_id, n_envs=args.n_envs).record
        n = int(record["episodes"])
        s, c = round(record["success_rate"] * n), round(record["collision_rate"] * n)
        rollouts = sum(p.rollouts for p in made) / max(1, sum(p.checks for p in made))
        (sl, sh), (cl, ch) = record["success_rate_ci95"], record["collision_rate_ci95"]  # Wilson, the harness's
        print(f"| {label} | {100 * s / n:.2f} % | [{100 * sl:.2f}, {100 * sh:.2f}] | {100 * c / n:.2f} % | "
              f"[{100 * cl:.2f}, {100 * ch:.2f}] | {rollouts:.2f} |")
        out.append({"what": label, "episodes": n, "success": s, "collisions": c, "rollouts_per_check": rollouts})
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"model": args.model, "env_id": args.env_id, "seed": args.seed, "rows": out}, f, indent=1)


if __name__ == "__main__":
    main()
