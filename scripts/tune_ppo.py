"""Ray Tune sweep of the SB3 PPO hyperparameters (hyperparams/ppo.yml), on this machine or on a Ray cluster.

Each trial trains SB3 PPO (one CPU) with the YAML entry of --action-mode and its sampled values, then runs the
deterministic policy on the same seeded validation episodes (--eval-seed; keep the test seeds for the final claim)
and reports the success rate with its Wilson 95 % interval. Runs in ``.venv-rllib`` (``bash scripts/setup.sh rllib``).

    .venv-rllib/bin/python scripts/tune_ppo.py --trials 4 --timesteps 100000                # this machine
    .venv-rllib/bin/python scripts/tune_ppo.py --address auto --trials 32 --timesteps 2000000  # a Ray cluster
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import ray
import yaml
from ray import tune

from agents.training.rllib import sb3_ppo_trial

#: The sampled hyperparameters (everything else comes from hyperparams/ppo.yml).
SEARCH_SPACE = {
    "learning_rate": tune.loguniform(1e-4, 1e-3),
    "clip_range": tune.choice([0.1, 0.2, 0.3]),
    "gae_lambda": tune.choice([0.9, 0.95, 0.98]),
    "n_epochs": tune.choice([5, 10, 20]),
}

REPORTED = ("success_rate", "success_low", "success_high", "collision_rate", "eval_episodes", "timesteps")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--action-mode", default="residual", choices=("residual", "joint_velocity"))
    p.add_argument("--trials", type=int, default=4, help="sampled configurations (Tune's num_samples)")
    p.add_argument("--timesteps", type=int, default=100_000, help="SB3 env steps per trial")
    p.add_argument("--chunks", type=int, default=1, help="evaluations (tune.report calls) per trial")
    p.add_argument("--eval-episodes", type=int, default=500, help="validation episodes per evaluation")
    p.add_argument("--eval-seed", type=int, default=555, help="seed of the validation episodes (not a test seed)")
    p.add_argument("--seed", type=int, default=0, help="training seed of every trial")
    p.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE",
                   help="fixed override of the YAML entry for every trial (value parsed as YAML), e.g. n_envs=4")
    p.add_argument("--cpus-per-trial", type=float, default=1.0)
    p.add_argument("--address", default=None,
                   help="Ray cluster to join ('auto', or 'ray://host:10001'); default: start Ray on this machine")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray instance (without --address)")
    p.add_argument("--storage-path", default=None,
                   help="where Tune keeps the results (on a cluster: a folder every node sees, or s3://...)")
    p.add_argument("--name", default="tune_ppo", help="experiment name")
    p.add_argument("--json", type=Path, default=None, help="also write the per-trial results here")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    fixed = {}
    for item in args.hp:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--hp expects KEY=VALUE, got {item!r}")
        fixed[key.strip()] = yaml.safe_load(value)
    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(address="local", num_cpus=args.num_cpus, include_dashboard=False)  # never an existing one
    param_space = {
        "action_mode": args.action_mode,
        "hp": {**SEARCH_SPACE, **fixed, "n_timesteps": args.timesteps},
        "chunks": args.chunks,
        "eval_episodes": args.eval_episodes,
        "eval_seed": args.eval_seed,
        "seed": args.seed,
    }
    tuner = tune.Tuner(
        tune.with_resources(sb3_ppo_trial, {"cpu": args.cpus_per_trial}),
        param_space=param_space,
        tune_config=tune.TuneConfig(metric="success_rate", mode="max", num_samples=args.trials),
        run_config=tune.RunConfig(name=args.name, storage_path=args.storage_path, verbose=1),
    )
    grid = tuner.fit()
    rows = []
    for result in grid:
        if result.error is not None:
            print(f"trial failed: {result.error}", file=sys.stderr)
            continue
        sampled = {key: result.config["hp"][key] for key in SEARCH_SPACE}
        last = result.metrics  # the trial's last tune.report
        rows.append({"trial": str(last.get("trial_id", Path(result.path).name)), "hyperparams": sampled,
                     **{key: last[key] for key in REPORTED}})
    rows.sort(key=lambda r: -r["success_rate"])
    print(f"\n{len(rows)} of {len(grid)} trials finished; validation episodes: seed {args.eval_seed}")
    print("| trial | " + " | ".join(SEARCH_SPACE) + " | success (95 % Wilson) | collisions | steps |")
    print("|---|" + "---:|" * (len(SEARCH_SPACE) + 3))
    for r in rows:
        values = " | ".join(f"{r['hyperparams'][k]:.3g}" if isinstance(r["hyperparams"][k], float)
                            else str(r["hyperparams"][k]) for k in SEARCH_SPACE)
        print(f"| {r['trial']} | {values} | {100 * r['success_rate']:.2f} % "
              f"[{100 * r['success_low']:.2f}, {100 * r['success_high']:.2f}] | {100 * r['collision_rate']:.2f} % "
              f"| {int(r['timesteps'])} |")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2, default=float) + "\n")
    ray.shutdown()
    return 0 if len(rows) == len(grid) else 1


if __name__ == "__main__":
    sys.exit(main())
