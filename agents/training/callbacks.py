"""Stable-Baselines3 callbacks for ``RedundantAvoid-v0``: safety metrics of training episodes
(:class:`EpisodeSafetyCallback`, from ``model.ep_info_buffer``: the env must be in ``VecMonitor(...,
info_keywords=MONITOR_INFO_KEYWORDS)``) and of evaluations (:class:`SafetyEvalCallback`, SB3's ``EvalCallback``
on a fixed evaluation set, with ``learning_curve.csv`` and history kept when training resumes).
"""

from __future__ import annotations

import csv
import os
import re
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import sync_envs_normalization

from agents.training.sb3 import CONFIG_FILE, LEARNING_CURVE_COLUMNS, VECNORMALIZE_FILE
from redundant_avoid_env.validation import integer_in_range

__all__ = ["EpisodeSafetyCallback", "SafetyEvalCallback"]


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


def prune_replay_buffers(folder: str | Path, prefix: str, keep: int) -> list[Path]:
    """Delete all but the ``keep`` latest ``<prefix>_replay_buffer_<N>_steps.pkl`` of ``folder`` (``keep`` 0: none
    deleted); the deleted paths. Only the buffers go: the checkpoints and their VecNormalize stay."""
    integer_in_range("keep", keep, 0)
    pattern = re.compile(rf"^{re.escape(prefix)}_replay_buffer_(\d+)_steps\.pkl$")
    found = sorted(((int(m.group(1)), path) for path in Path(folder).iterdir()
                    if (m := pattern.match(path.name))), key=lambda item: item[0])
    doomed = [path for _, path in found[:-keep]] if keep else []
    for path in doomed:
        path.unlink()
    return doomed


class BufferPruningCheckpointCallback(CheckpointCallback):
    """SB3's ``CheckpointCallback`` that keeps the replay buffer of only the ``keep_buffers`` latest
    checkpoints (0: every one, as SB3 does). Why: a buffer is its whole capacity (~0.3 GB for 1 M level-0
    transitions), so one per checkpoint fills a disk over a long run, while ``--resume`` needs only the one it
    resumes from. An older checkpoint still resumes, with an empty buffer and the warning that says so."""

    def __init__(self, *args: Any, keep_buffers: int = 1, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.keep_buffers = integer_in_range("keep_buffers", keep_buffers, 0)  # refused here, not at a checkpoint

    def _on_step(self) -> bool:
        result = super()._on_step()
        if self.save_replay_buffer and self.n_calls % self.save_freq == 0:
            prune_replay_buffers(self.save_path, self.name_prefix, self.keep_buffers)
        return result


class EpisodeSafetyCallback(BaseCallback):
    """Log safety statistics of recent training episodes after each rollout (before SB3 dumps its logs).

    Records ``rollout/collision_rate`` (share of episodes with any collision), ``rollout/success_rate_monitor``
    (goal reached without a collision; equals SB3's own ``rollout/success_rate``), ``rollout/mean_min_clearance``
    (mean over episodes of the smallest link clearance) and ``rollout/mean_n_collisions`` (steps in collision).
    """

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        episodes = [e for e in (self.model.ep_info_buffer or []) if "collided" in e]
        if not episodes:
            return
        self.logger.record("rollout/collision_rate", _mean([float(e["collided"]) for e in episodes]))
        self.logger.record("rollout/success_rate_monitor", _mean([float(e["is_success"]) for e in episodes]))
        clearances = [float(e["episode_min_clearance"]) for e in episodes if np.isfinite(e["episode_min_clearance"])]
        if clearances:
            self.logger.record("rollout/mean_min_clearance", _mean(clearances))
        self.logger.record("rollout/mean_n_collisions", _mean([float(e["n_collisions"]) for e in episodes]))


class SafetyEvalCallback(EvalCallback):
    """``EvalCallback`` with safety metrics, a fixed evaluation set and a CSV learning curve.

    Args (beyond ``EvalCallback``'s):
        eval_seed: the eval env is seeded with it before every evaluation, so every evaluation plays the same
            episodes (``None``: episodes continue the env's stream).
        learning_curve_path: CSV file getting one row per evaluation (columns ``LEARNING_CURVE_COLUMNS``).
        eval_at_start: evaluate once before the first update (skipped when resuming); gives the curve its
            starting point, for the residual mode the analytic controller's score.
        resume: keep the rows of ``learning_curve.csv`` and the results of ``evaluations.npz`` up to the model's
            timesteps and continue them (and the best mean reward and the wall time), instead of starting over.
        config_path: a ``config.json`` copied next to the best model, so that the best model folder is
            self-contained for tools that read it.
    """

    def __init__(
        self,
        *args: Any,
        eval_seed: int | None = None,
        learning_curve_path: str | os.PathLike | None = None,
        eval_at_start: bool = False,
        resume: bool = False,
        config_path: str | os.PathLike | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.eval_seed = eval_seed
        self.learning_curve_path = Path(learning_curve_path) if learning_curve_path is not None else None
        self.eval_at_start = eval_at_start
        self.resume = resume
        self.config_path = Path(config_path) if config_path is not None else None
        self._collided_buffer: list[bool] = []
        self._clearance_buffer: list[float] = []
        self._start_time = time.time()
        self._wall_time_offset = 0.0
        self.last_metrics: dict[str, float] = {}

    # -- set-up --------------------------------------------------------------------------------------------
    def _init_callback(self) -> None:
        super()._init_callback()
        self._start_time = time.time()
        if self.resume:
            self._load_history(self.model.num_timesteps)
        elif self.learning_curve_path is not None:
            self._write_curve_rows([], mode="w")

    def _load_history(self, num_timesteps: int) -> None:
        """Keep earlier evaluations up to ``num_timesteps`` (a resumed run may restart from an older checkpoint)."""
        if self.learning_curve_path is not None:
            rows: list[dict[str, str]] = []
            if self.learning_curve_path.is_file():
                with self.learning_curve_path.open(newline="") as file:
                    rows = [r for r in csv.DictReader(file) if float(r["timesteps"]) <= num_timesteps]
            if rows and rows[-1].get("wall_time_s"):
                self._wall_time_offset = float(rows[-1]["wall_time_s"])
            self._write_curve_rows(rows, mode="w")
        if self.log_path is not None and os.path.isfile(self.log_path + ".npz"):
            with np.load(self.log_path + ".npz") as data:
                keep = np.asarray(data["timesteps"]) <= num_timesteps
                results = np.asarray(data["results"])
                if results.ndim == 2 and results.shape[1] == self.n_eval_episodes:
                    self.evaluations_timesteps = [int(t) for t in np.asarray(data["timesteps"])[keep]]
                    self.evaluations_results = results[keep].tolist()
                    self.evaluations_length = np.asarray(data["ep_lengths"])[keep].tolist()
                    if "successes" in data and len(data["successes"]) == len(keep):
                        self.evaluations_successes = np.asarray(data["successes"])[keep].tolist()
                    if self.evaluations_results:
                        self.best_mean_reward = float(np.max(np.mean(self.evaluations_results, axis=1)))

    def _write_curve_rows(self, rows: list[dict[str, Any]], mode: str) -> None:
        assert self.learning_curve_path is not None
        self.learning_curve_path.parent.mkdir(parents=True, exist_ok=True)
        new_file = mode == "w" or not self.learning_curve_path.is_file()
        with self.learning_curve_path.open(mode if not new_file else "w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=LEARNING_CURVE_COLUMNS, extrasaction="ignore")
            if new_file:
                writer.writeheader()
            writer.writerows(rows)

    def _on_training_start(self) -> None:
        if self.eval_at_start and not self.resume and self.eval_freq > 0:
            self._evaluate()

    # -- evaluation ----------------------------------------------------------------------------------------
    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        if not locals_["done"]:
            return
        info = locals_["info"]
        if "collided" in info:
            self._collided_buffer.append(bool(info["collided"]))
        if "episode_min_clearance" in info:
            self._clearance_buffer.append(float(info["episode_min_clearance"]))
        # Recorded as a running value so that the logger dump at the end of the evaluation includes it.
        if self._collided_buffer:
            self.logger.record("eval/collision_rate", _mean([float(c) for c in self._collided_buffer]))
        finite = [c for c in self._clearance_buffer if np.isfinite(c)]
        if finite:
            self.logger.record("eval/mean_min_clearance", _mean(finite))
            self.logger.record("eval/worst_min_clearance", float(np.min(finite)))

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            return self._evaluate()
        return True

    def _evaluate(self) -> bool:
        """One evaluation: as ``EvalCallback._on_step`` does it, plus the safety metrics and the CSV row."""
        continue_training = True
        if self.model.get_vec_normalize_env() is not None:
            try:
                sync_envs_normalization(self.training_env, self.eval_env)
            except AttributeError as error:
                raise AssertionError("training and eval env are not wrapped the same way (VecNormalize)") from error
        if self.eval_seed is not None:
            self.eval_env.seed(self.eval_seed)
        self._is_success_buffer = []
        self._collided_buffer = []
        self._clearance_buffer = []
        started = time.perf_counter()
        episode_rewards, episode_lengths = evaluate_policy(
            self.model,
            self.eval_env,
            n_eval_episodes=self.n_eval_episodes,
            render=self.render,
            deterministic=self.deterministic,
            return_episode_rewards=True,
            warn=self.warn,
            callback=self._log_success_callback,
        )
        eval_time = time.perf_counter() - started
        assert isinstance(episode_rewards, list) and isinstance(episode_lengths, list)

        if self.log_path is not None:
            self.evaluations_timesteps.append(self.num_timesteps)
            self.evaluations_results.append(episode_rewards)
            self.evaluations_length.append(episode_lengths)
            kwargs = {}
            if self._is_success_buffer:
                self.evaluations_successes.append(self._is_success_buffer)
                kwargs = {"successes": self.evaluations_successes}
            np.savez(self.log_path, timesteps=self.evaluations_timesteps, results=self.evaluations_results,
                     ep_lengths=self.evaluations_length, **kwargs)

        mean_reward, std_reward = float(np.mean(episode_rewards)), float(np.std(episode_rewards))
        mean_ep_length = float(np.mean(episode_lengths))
        self.last_mean_reward = mean_reward
        finite = [c for c in self._clearance_buffer if np.isfinite(c)]
        metrics = {
            "timesteps": self.num_timesteps,
            "success_rate": _mean([float(s) for s in self._is_success_buffer]),
            "collision_rate": _mean([float(c) for c in self._collided_buffer]),
            "mean_reward": mean_reward,
            "std_reward": std_reward,
            "mean_ep_length": mean_ep_length,
            "mean_min_clearance": _mean(finite),
            "n_episodes": len(episode_rewards),
            "eval_time_s": round(eval_time, 3),
            "wall_time_s": round(self._wall_time_offset + time.time() - self._start_time, 3),
        }
        self.last_metrics = metrics
        if self.verbose >= 1:
            print(f"Eval num_timesteps={self.num_timesteps}, episode_reward={mean_reward:.2f} +/- {std_reward:.2f}, "
                  f"success {100 * metrics['success_rate']:.1f}%, collision {100 * metrics['collision_rate']:.1f}%, "
                  f"min clearance {metrics['mean_min_clearance']:.3f}, length {mean_ep_length:.1f} "
                  f"({eval_time:.1f} s)")
        self.logger.record("eval/mean_reward", mean_reward)
        self.logger.record("eval/mean_ep_length", mean_ep_length)
        if self._is_success_buffer:
            self.logger.record("eval/success_rate", metrics["success_rate"])
        self.logger.record("eval/time_s", eval_time)
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)

        if self.learning_curve_path is not None:
            self._write_curve_rows([metrics], mode="a")

        if mean_reward > self.best_mean_reward:
            if self.verbose >= 1:
                print("New best mean reward!")
            if self.best_model_save_path is not None:
                self._save_best()
            self.best_mean_reward = mean_reward
            if self.callback_on_new_best is not None:
                continue_training = self.callback_on_new_best.on_step()
        if self.callback is not None:
            continue_training = continue_training and self._on_event()
        return continue_training

    def _save_best(self) -> None:
        assert self.best_model_save_path is not None
        folder = Path(self.best_model_save_path)
        self.model.save(folder / "best_model")
        normalizer = self.model.get_vec_normalize_env()
        if normalizer is not None:
            normalizer.save(str(folder / VECNORMALIZE_FILE))
        if self.config_path is not None and self.config_path.is_file() and self.config_path.parent != folder:
            shutil.copyfile(self.config_path, folder / CONFIG_FILE)
