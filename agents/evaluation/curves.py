"""Learning curves over seeds: the interquartile mean (IQM) and stratified-bootstrap 95 % intervals (rliable).

Each run folder (``agents.train``) logs ``learning_curve.csv``: its periodic evaluations on a fixed episode set
(``--eval-seed``, re-applied at every evaluation). :func:`read_runs` aligns the runs of one recipe on their common
evaluation steps; :func:`iqm_curves` gives, per step, the IQM over the runs and its interval (rliable's
``get_interval_estimates`` with the stratified bootstrap over runs); :func:`plot_iqm_curves` draws them.
rliable (``pip install 'redundant-avoid[plots]'``) and matplotlib are imported only here.
:func:`checkpoint_curve` re-measures a run's curve from its checkpoints in another acting mode (a SAC run trained
with mean-action evaluations, deployed sampled).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["METRICS", "checkpoint_curve", "iqm_curves", "plot_iqm_curves", "read_runs", "write_learning_curve",
           "write_summary"]

#: Columns of ``learning_curve.csv`` that may be aggregated (fractions of the evaluation's episodes).
METRICS = ("success_rate", "collision_rate")


def read_runs(run_dirs: Sequence[str | Path], metric: str = "success_rate"
              ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """``(steps (T,), scores (runs, T))``: ``metric`` of each run at the evaluation steps all runs reached."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    if not run_dirs:
        raise ValueError("run_dirs must name at least one run folder")
    curves = []
    for run in run_dirs:
        path = Path(run) / "learning_curve.csv"
        if not path.is_file():
            raise ValueError(f"{run}: no learning_curve.csv (a run folder of agents.train is needed)")
        with path.open() as file:
            rows = list(csv.DictReader(file))
        curves.append({int(float(r["timesteps"])): float(r[metric]) for r in rows})
    # Evaluations fall on multiples of the rollout size; runs of one recipe share them.
    common = sorted(set.intersection(*(set(c) for c in curves)))
    if not common:
        raise ValueError("the runs share no evaluation step")
    return np.array(common, dtype=np.int64), np.array([[c[t] for t in common] for c in curves])


def iqm_curves(scores: Mapping[str, NDArray[np.float64]], reps: int = 2000, seed: int = 0
               ) -> tuple[dict[str, NDArray[np.float64]], dict[str, NDArray[np.float64]]]:
    """Per recipe (``scores[name]``: ``(runs, T)``), the IQM over runs at each step ``(T,)`` and its stratified-
    bootstrap 95 % interval ``(2, T)`` (rliable; one task, so the strata are the runs)."""
    from rliable import library as rly
    from rliable import metrics

    def iqm_per_step(values: NDArray[np.float64]) -> NDArray[np.float64]:  # values: (runs, tasks, T)
        return np.array([metrics.aggregate_iqm(values[..., t]) for t in range(values.shape[-1])])

    score_dict = {name: np.asarray(s, dtype=np.float64)[:, None, :] for name, s in scores.items()}
    return rly.get_interval_estimates(score_dict, iqm_per_step, reps=reps,
                                      random_state=np.random.RandomState(seed))


def plot_iqm_curves(steps: Mapping[str, NDArray[np.int64]], points: Mapping[str, NDArray[np.float64]],
                    intervals: Mapping[str, NDArray[np.float64]], out: str | Path, ylabel: str,
                    title: str = "", ymax: float = 1.0) -> Path:
    """One axis: each recipe's IQM against env steps (millions), with its 95 % band; written to ``out``. The axis
    runs from 0 to ``ymax`` (a rate: at most 1; lower for rare events such as collisions)."""
    if not (isinstance(ymax, (int, float)) and np.isfinite(ymax) and 0.0 < ymax <= 1.0):
        raise ValueError(f"ymax must be a number in (0, 1], got {ymax!r}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    for name in points:
        x = np.asarray(steps[name]) / 1e6
        ax.plot(x, points[name], label=name, linewidth=2)
        ax.fill_between(x, intervals[name][0], intervals[name][1], alpha=0.25)
    ax.set_xlabel("env steps (millions)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(-0.02 * ymax, 1.02 * ymax)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    if title:
        ax.set_title(title, fontsize="medium")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def write_summary(path: str | Path, steps: Mapping[str, NDArray[np.int64]],
                  points: Mapping[str, NDArray[np.float64]], intervals: Mapping[str, NDArray[np.float64]],
                  runs: Mapping[str, Sequence[str]], metric: str) -> Path:
    """The curves as JSON (steps, IQM, interval bounds per recipe, the run folders behind them)."""
    document = {"metric": metric, "aggregate": "IQM over runs, stratified bootstrap 95 % (rliable)", "recipes": {
        name: {"runs": [str(r) for r in runs[name]], "steps": np.asarray(steps[name]).tolist(),
               "iqm": np.asarray(points[name]).tolist(), "low": np.asarray(intervals[name][0]).tolist(),
               "high": np.asarray(intervals[name][1]).tolist()} for name in points}}
    path = Path(path)
    path.write_text(json.dumps(document, indent=1) + "\n")
    return path


def _checkpoint_steps(path: Path) -> int:
    """``rl_model_250000_steps.zip`` -> 250000."""
    try:
        return int(path.stem.split("_")[-2])
    except (IndexError, ValueError):
        raise ValueError(f"{path}: not a checkpoint name rl_model_<steps>_steps.zip") from None


def checkpoint_curve(run: str | Path, episodes: int, seed: int, deterministic: bool, n_envs: int = 50,
                     *, trust_pickle: bool = False) -> list[dict[str, float]]:
    """One row per checkpoint of ``run`` (and its final ``model.zip``): ``timesteps``, ``success_rate``,
    ``collision_rate``, ``n_episodes`` on ``episodes`` seeded episodes of the run's env, the policy acting by its
    mean action (``deterministic``) or sampled from ``seed``. Unpickles the checkpoints (``trust_pickle``)."""
    import tempfile

    from agents.evaluation.harness import evaluate
    from agents.policies.model_files import save_mlp_policy, sb3_to_mlp
    from agents.policies.registry import POLICY_ENV_KEYS
    from agents.policies.run_folder import RunFolder
    from agents.policies.sb3_files import load_policy

    run = Path(run)
    record = RunFolder(run).read_config() if (run / RunFolder.CONFIG).is_file() else {}
    checkpoints = sorted(run.glob("checkpoints/*.zip"), key=_checkpoint_steps)
    items = [(_checkpoint_steps(p), p) for p in checkpoints]
    final = run / RunFolder.MODEL
    if final.is_file() and record.get("total_timesteps") not in {steps for steps, _ in items}:
        items.append((int(record.get("total_timesteps", 0)), final))
    if not items:
        raise ValueError(f"{run}: no checkpoints/*.zip and no {RunFolder.MODEL}")
    env_kwargs = {k: v for k, v in dict(record.get("env_kwargs") or {}).items() if k in POLICY_ENV_KEYS}
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for steps, path in items:
            model, normalizer, _ = load_policy(path, trust_pickle=trust_pickle)
            save_mlp_policy(folder, sb3_to_mlp(model, normalizer), env_kwargs, "sb3", f"checkpoint {path.name}",
                            env_id=str(record.get("env_id", "RedundantAvoid-v0")))
            r = evaluate(folder, episodes, seed, env_id=str(record.get("env_id", "RedundantAvoid-v0")),
                         n_envs=n_envs, deterministic=deterministic).record
            rows.append({"timesteps": steps, "success_rate": r["success_rate"], "collision_rate": r["collision_rate"],
                         "n_episodes": r["episodes"]})
    return rows


def write_learning_curve(folder: str | Path, rows: Sequence[Mapping[str, float]]) -> Path:
    """``rows`` as ``folder/learning_curve.csv`` (the columns :func:`read_runs` reads)."""
    path = Path(folder) / "learning_curve.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=["timesteps", "success_rate", "collision_rate", "n_episodes"])
        writer.writeheader()
        writer.writerows(rows)
    return path

