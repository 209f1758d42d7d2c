#!/usr/bin/env python
"""Train PPO (Stable-Baselines3) on ``RedundantAvoid-v0`` into a run folder (``agents.policies.run_folder.RunFolder``).

Examples::

    python scripts/train_ppo.py --action-mode residual --total-timesteps 2000000 --seed 0 --out runs/ppo_residual
    python scripts/train_ppo.py --action-mode residual --total-timesteps 4000000 --out runs/ppo_residual \\
        --resume runs/ppo_residual/checkpoints/rl_model_2000000_steps.zip

A front end of ``agents.training.train.main`` (the same as ``redundant-avoid train ...``); ``--help`` lists every option
and ``agents.training.train`` documents the run folder it writes.
"""

from agents.training.train import main

if __name__ == "__main__":
    main()
