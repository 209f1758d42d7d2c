"""Train PPO with Ray RLlib on a registered env, on this machine or on a Ray cluster, and export the policy.

Runs in ``.venv-rllib`` (``bash scripts/setup.sh rllib``). The exported ``mlp-v1`` folder is evaluated with the
project's own harness in the main ``.venv``, no Ray needed (``scripts/evaluate.py --policy OUT/policy``).

    .venv-rllib/bin/python scripts/train_rllib.py --iterations 10 --out runs/rllib_ppo            # this machine
    .venv-rllib/bin/python scripts/train_rllib.py --address auto --env-runners 8 --envs-per-runner 16 \
        --iterations 200 --out runs/rllib_ppo                                                     # a Ray cluster
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import ray

from agents.training.rllib import EPISODE_METRICS, export_mlp_v1, ppo_config, train


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--env-id", default="RedundantAvoid-v0", help="any registered env id")
    p.add_argument("--action-mode", default="residual", choices=("residual", "joint_velocity"))
    p.add_argument("--env-kwargs", default="{}", help="further env arguments, as JSON")
    p.add_argument("--address", default=None,
                   help="Ray cluster to join ('auto', or 'ray://host:10001'); default: start Ray on this machine")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray instance (without --address)")
    p.add_argument("--env-runners", type=int, default=0, help="sampling processes (0: sample in the driver)")
    p.add_argument("--envs-per-runner", type=int, default=8, help="envs each runner steps (RLlib's sync vector env)")
    p.add_argument("--iterations", type=int, default=10, help="algo.train() calls")
    p.add_argument("--train-batch-size", type=int, default=4000, help="env steps per iteration")
    p.add_argument("--minibatch-size", type=int, default=500)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--hidden", type=int, nargs="+", default=[128, 128], help="actor and critic hidden sizes")
    p.add_argument("--activation", default="tanh", choices=("tanh", "relu"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoint-every", type=int, default=0, help="checkpoint every N iterations (0: final only)")
    p.add_argument("--out", type=Path, default=Path("runs/rllib_ppo"),
                   help="run folder: checkpoints/, policy/ (mlp-v1 export), progress.jsonl")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    env_kwargs = {**json.loads(args.env_kwargs), "action_mode": args.action_mode}
    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(address="local", num_cpus=args.num_cpus, include_dashboard=False)  # never an existing one
    print(f"ray: {ray.cluster_resources().get('CPU', 0):.0f} CPUs on {len(ray.nodes())} node(s)", flush=True)
    config = ppo_config(
        args.env_id, env_kwargs, num_env_runners=args.env_runners, num_envs_per_env_runner=args.envs_per_runner,
        hidden_sizes=args.hidden, activation=args.activation, train_batch_size=args.train_batch_size,
        minibatch_size=args.minibatch_size, num_epochs=args.epochs, lr=args.lr, gamma=args.gamma, seed=args.seed,
    )
    algo = config.build_algo()
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with (args.out / "progress.jsonl").open("w") as log:

        def report(i: int, row: dict) -> None:
            row["wall_seconds"] = round(time.perf_counter() - start, 1)
            log.write(json.dumps(row) + "\n")
            log.flush()
            metrics = " ".join(f"{k}={row[k]:.3f}" for k in EPISODE_METRICS)
            print(f"iter {i:4d}  steps {row['env_steps']:8d}  episodes {row['episodes']:6d}  "
                  f"return {row['episode_return_mean']:8.3f}  {metrics}  ({row['wall_seconds']:.0f} s)", flush=True)

        train(algo, args.iterations, args.out / "checkpoints", args.checkpoint_every, report)
    policy = export_mlp_v1(algo.get_module(), args.out / "policy", env_id=args.env_id, env_kwargs=env_kwargs,
                           source=f"scripts/train_rllib.py {' '.join(argv if argv is not None else sys.argv[1:])}")
    print(f"checkpoint: {args.out / 'checkpoints' / 'final'}\npolicy (mlp-v1): {policy}")
    algo.stop()
    ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
