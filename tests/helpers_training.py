"""What the off-policy recipe tests (SAC, TQC) share: a run small enough for a test."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def small_off_policy_args(algo: str, action_mode: str) -> list[str]:
    """``redundant-avoid train`` options for a few thousand steps of ``algo`` (4 sub-envs, a small buffer and batch,
    a checkpoint and an evaluation every 1024 steps), without ``--total-timesteps`` and ``--out``."""
    return ["--algo", algo, "--action-mode", action_mode, "--n-envs", "4", "--hp", "learning_starts=256",
            "--hp", "batch_size=64", "--hp", "buffer_size=10000", "--eval-freq", "1024", "--eval-episodes", "4",
            "--eval-seed", "5000", "--checkpoint-freq", "1024", "--no-progress-bar", "--verbose", "0", "--seed", "3"]


def small_off_policy_run(tmp_path_factory: Any, algo: str, action_mode: str, total_timesteps: int = 2048,
                         extra: list[str] | None = None) -> Path:
    """A finished run folder of :func:`small_off_policy_args` (``tmp_path_factory``: pytest's, for a module's
    fixture), ``extra`` options added."""
    from agents.training.train import main as train_main

    out = tmp_path_factory.mktemp(algo) / "run"
    train_main(["--total-timesteps", str(total_timesteps), "--out", str(out),
                *small_off_policy_args(algo, action_mode), *(extra or [])])
    return out


def check_resumes_with_its_algorithm(run: Path, algo: str) -> None:
    """``--resume`` of the run's last checkpoint to 3072 steps trains a second segment with the same algorithm."""
    import json

    from agents.training.config import TrainConfig
    from agents.training.train import train

    checkpoint = max((run / "checkpoints").glob("*.zip"), key=lambda p: int(p.stem.split("_")[-2]))
    config = TrainConfig.from_run(checkpoint, total_timesteps=3072, progress_bar=False, verbose=0)
    assert config.algo == algo
    train(config)
    record = json.loads((run / "config.json").read_text())
    assert record["algo"] == algo.upper() and record["total_timesteps"] >= 3072 and len(record["segments"]) == 2
