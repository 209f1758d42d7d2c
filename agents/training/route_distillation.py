"""Distil the planner's route choice into a network: labels across processes, DAgger on the learner's states.

The learning problem (see :mod:`agents.policies.route`): observation -> the planner's waypoint command ``k`` steps
ahead, replanned from that state alone. The shield executes whatever proposes the route (the planner in round 0,
the network in the DAgger rounds), so every visited state is one the deployed composition can reach.

* :func:`collect_route_labels` runs ``workers`` processes; each steps its own vector env of the level under the
  shield, the chooser being the planner (``learner=None``) or the network (DAgger; with probability ``beta`` per
  episode the planner acts instead), with optional Gaussian noise on the proposal (DART), and labels **every**
  visited state with the planner replanned from it. Each worker writes what it has every ``save_every`` steps
  (``worker{w}.npz``, plain arrays) and stops after ``max_states`` states or ``max_seconds``.
* :func:`fit_route_network` regresses an MLP on the aggregated labels (torch, Adam, MSE) and returns an
  :class:`agents.policies.model_files.MlpPolicy`.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.policies.route import ROUTE_ENV_KWARGS, RouteLabeler, RouteSettings
from agents.training.labelled_data import LabelledArrays

__all__ = ["RouteData", "collect_route_labels", "fit_mlp", "fit_route_network", "load_route_data", "repace_labels",
           "save_route_model"]


@dataclass
class RouteData(LabelledArrays):
    """Labelled states: ``observations (T, D)``, ``labels (T, n)``, ``planned (T,)`` (a collision-free plan was
    found; else the label is the controller's command), ``planner_acted (T,)``; finished episodes' outcomes."""

    KIND = "route-distillation data"

    observations: NDArray[np.float32]
    labels: NDArray[np.float32]
    planned: NDArray[np.bool_]
    planner_acted: NDArray[np.bool_]
    episode_success: NDArray[np.bool_]
    episode_collided: NDArray[np.bool_]


def load_route_data(paths: list[str | Path]) -> RouteData:
    """The concatenation of ``worker*.npz`` files (``allow_pickle=False``)."""
    return RouteData.load(paths)


@dataclass(frozen=True)
class _Job:
    env_id: str
    worker: int
    seed: int
    n_envs: int
    settings: RouteSettings
    learner: Any  # MlpPolicy or None
    beta: float
    noise: float
    max_states: int
    max_seconds: float
    save_every: int
    out: str
    label_every: int = 1


def _collect(job: _Job) -> dict[str, Any]:
    from gymnasium.vector import AutoresetMode

    from agents.policies.shield import ShieldConfig, ShieldedPolicy
    from redundant_avoid_env import LEVELS
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    level = LEVELS[job.env_id]
    venv = RedundantAvoidVectorEnv(num_envs=job.n_envs, autoreset_mode=AutoresetMode.SAME_STEP,
                                   max_episode_steps=level.max_episode_steps, **{**level.kwargs, **ROUTE_ENV_KWARGS})
    cfg = venv.settings
    layout = venv.observation_layout
    labeler = RouteLabeler(layout, job.settings, tuple(cfg.link_lengths), cfg.max_joint_speed,
                           cfg.workspace_half_width, cfg.base_keepout)
    shield = ShieldedPolicy(venv, None, ShieldConfig(inner_output="command"))
    rng = np.random.default_rng(job.seed)
    obs, _ = venv.reset(seed=job.seed)
    planner_rows = (rng.random(job.n_envs) < job.beta) if job.learner is not None else np.ones(job.n_envs, bool)
    noisy_rows = rng.random(job.n_envs) < 0.5
    record: dict[str, list[Any]] = {"observations": [], "labels": [], "planned": [], "planner_acted": []}
    outcomes: list[tuple[bool, bool]] = []
    started = time.perf_counter()
    meta = {"env_id": job.env_id, "worker": job.worker, "seed": job.seed, "n_envs": job.n_envs,
            "settings": vars(job.settings), "learner": job.learner is not None, "beta": job.beta, "noise": job.noise}

    def dump() -> RouteData:
        data = RouteData(np.concatenate(record["observations"]).astype(np.float32),
                         np.concatenate(record["labels"]).astype(np.float32),
                         np.concatenate(record["planned"]), np.concatenate(record["planner_acted"]),
                         np.array([o[0] for o in outcomes], dtype=bool), np.array([o[1] for o in outcomes], dtype=bool))
        data.save(Path(job.out) / f"worker{job.worker}.npz",
                  {**meta, "states": len(data), "wall_s": round(time.perf_counter() - started, 1),
                   "plans": labeler.plans_made, "planning_s": round(labeler.planning_seconds, 1)})
        return data

    steps = 0
    rows = np.arange(job.n_envs)
    while True:
        # The planner labels the rows it drives (it needs the label to act) and, of the learner's rows, every
        # ``label_every``-th step of each (staggered): neighbouring states of one episode are nearly the same.
        wanted = planner_rows | ((steps + rows) % job.label_every == 0)
        labels = np.zeros((job.n_envs, layout.n_joints), dtype=np.float32)
        planned = np.zeros(job.n_envs, dtype=bool)
        labels[wanted], planned[wanted] = labeler(obs[wanted])
        source = labels.astype(np.float64)
        if job.learner is not None:
            learned = np.asarray(job.learner(obs), dtype=np.float64)
            source = np.where(planner_rows[:, None], source, learned)
        proposal = np.clip(job.settings.gain * source, -1.0, 1.0)
        if job.noise > 0:
            proposal = np.clip(proposal + noisy_rows[:, None] * rng.normal(0.0, job.noise, proposal.shape), -1.0, 1.0)
        record["observations"].append(obs[wanted].copy())
        record["labels"].append(labels[wanted])
        record["planned"].append(planned[wanted])
        record["planner_acted"].append(planner_rows[wanted].copy())
        obs, _, terminated, truncated, info = venv.step(shield.shielded_action(obs, proposal))
        done = terminated | truncated
        for i in np.flatnonzero(done):
            outcomes.append((bool(info["final_info"]["is_success"][i]), bool(info["final_info"]["collided"][i])))
            if job.learner is not None:
                planner_rows[i] = rng.random() < job.beta
            noisy_rows[i] = rng.random() < 0.5
        steps += 1
        n_states = sum(len(part) for part in record["planned"])
        if steps % job.save_every == 0 or n_states >= job.max_states or time.perf_counter() - started > job.max_seconds:
            data = dump()
            if n_states >= job.max_states or time.perf_counter() - started > job.max_seconds:
                break
    venv.close()
    return {"worker": job.worker, "states": len(data), "episodes": int(data.episode_success.size),
            "success": float(data.episode_success.mean()) if data.episode_success.size else None,
            "wall_s": round(time.perf_counter() - started, 1), "plans": labeler.plans_made}


def collect_route_labels(out: str | Path, env_id: str = "RedundantAvoidLevel1-v0", seed: int = 0, workers: int = 2,
                         n_envs: int = 8, settings: RouteSettings | None = None, learner: Any = None,
                         beta: float = 0.0, noise: float = 0.0, max_states: int = 10_000,
                         max_seconds: float = 3600.0, save_every: int = 10, label_every: int = 1
                         ) -> list[dict[str, Any]]:
    """Label states across ``workers`` processes (see the module docstring); worker ``w`` seeds its env with
    ``seed + 1000 · w``; ``max_states`` and ``max_seconds`` are per worker; ``label_every``: a learner's row is
    labelled every this many steps. Returns each worker's summary."""
    for name, value in (("workers", workers), ("n_envs", n_envs), ("max_states", max_states),
                        ("save_every", save_every), ("label_every", label_every)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {beta!r}")
    if not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise must be a finite number >= 0, got {noise!r}")
    settings = settings or RouteSettings()
    jobs = [_Job(env_id, w, int(seed + 1000 * w), int(n_envs), settings, learner, float(beta), float(noise),
                 int(max_states), float(max_seconds), int(save_every), str(out), int(label_every))
            for w in range(workers)]
    if workers == 1:
        return [_collect(jobs[0])]
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else None
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method)) as pool:
        return list(pool.map(_collect, jobs))


def fit_route_network(data: RouteData, hidden: tuple[int, ...] = (256, 256), epochs: int = 200,
                      batch_size: int = 256, learning_rate: float = 1e-3, seed: int = 0,
                      weight_decay: float = 0.0) -> tuple[Any, dict[str, float]]:
    """An MLP (tanh hidden layers, normalized observations) regressed on ``data.labels``; returns the
    :class:`agents.policies.model_files.MlpPolicy` and the final training MSE and the labels' variance."""
    if len(data) == 0:
        raise ValueError("no labelled states to fit")
    return fit_mlp(data.observations, data.labels, hidden, epochs, batch_size, learning_rate, seed, weight_decay)


def fit_mlp(observations: NDArray[np.floating], targets: NDArray[np.floating], hidden: tuple[int, ...] = (256, 256),
            epochs: int = 200, batch_size: int = 256, learning_rate: float = 1e-3, seed: int = 0,
            weight_decay: float = 0.0) -> tuple[Any, dict[str, float]]:
    """An MLP (tanh hidden layers, normalized inputs, outputs clipped to [-1, 1] as ``mlp-v1`` clips them)
    regressed on ``targets`` in [-1, 1] (torch, Adam, cosine schedule, MSE); the
    :class:`agents.policies.model_files.MlpPolicy`, the final training MSE and the targets' variance."""
    import torch as th

    from agents.policies.model_files import MlpPolicy

    if len(observations) == 0 or len(observations) != len(targets):
        raise ValueError(f"observations and targets must be non-empty and of one length, got {len(observations)} "
                         f"and {len(targets)}")
    th.manual_seed(seed)
    x_np = np.asarray(observations, dtype=np.float64)
    mean, var = x_np.mean(axis=0), x_np.var(axis=0)
    eps = 1e-8
    x = th.as_tensor(((x_np - mean) / np.sqrt(var + eps)).clip(-10, 10), dtype=th.float32)
    y = th.as_tensor(np.asarray(targets), dtype=th.float32)
    sizes = [x.shape[1], *hidden, y.shape[1]]
    layers: list[Any] = []
    for i in range(len(sizes) - 1):
        layers.append(th.nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(th.nn.Tanh())
    net = th.nn.Sequential(*layers)
    optimizer = th.optim.Adam(net.parameters(), lr=learning_rate, weight_decay=weight_decay)
    schedule = th.optim.lr_scheduler.CosineAnnealingLR(optimizer, epochs)
    generator = th.Generator().manual_seed(seed)
    n = x.shape[0]
    for _ in range(epochs):
        order = th.randperm(n, generator=generator)
        for b in range(0, n, batch_size):
            index = order[b:b + batch_size]
            loss = th.mean((th.clamp(net(x[index]), -1.0, 1.0) - y[index]) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        schedule.step()
    with th.no_grad():
        mse = float(th.mean((th.clamp(net(x), -1.0, 1.0) - y) ** 2))
    linear = [m for m in net if isinstance(m, th.nn.Linear)]
    policy = MlpPolicy([m.weight.detach().numpy().copy() for m in linear],
                       [m.bias.detach().numpy().copy() for m in linear], "tanh", mean, var, 10.0, eps)
    label_var = float(np.var(np.asarray(targets, dtype=np.float64), axis=0).sum() / y.shape[1])
    return policy, {"train_mse": mse, "label_var": label_var, "states": int(n)}


def repace_labels(data: RouteData, lookahead: int, max_joint_speed: float = 0.2) -> RouteData:
    """Labels written as the plan's *paced* command ``clip(Δ / (k · max_joint_speed), −1, 1)`` (the first label
    definition, round 0 of the shipped model) turned into :class:`~agents.policies.route.RouteLabeler`'s
    ``Δ / max(‖Δ‖∞, max_joint_speed)``. Exact: a plan moves a joint by at most ``0.9 · max_joint_speed`` per step,
    so ``|Δ| < k · max_joint_speed`` was never clipped."""
    delta = data.labels.astype(np.float64) * lookahead * max_joint_speed
    labels = delta / np.maximum(np.abs(delta).max(axis=1, keepdims=True), max_joint_speed)
    return RouteData(data.observations, labels.astype(np.float32), data.planned, data.planner_acted,
                     data.episode_success, data.episode_collided)


def save_route_model(folder: str | Path, policy: Any, executor: Any, env_id: str, source: str,
                     record: dict[str, Any]) -> Path:
    """Write the network as ``mlp-v1`` with its composition: ``env_wrapper: {"route": executor}`` (the shield
    executes its route; :func:`agents.policies.registry.resolve_policy` deploys it so), deterministic."""
    from agents.policies.model_files import save_mlp_policy

    return save_mlp_policy(folder, policy, ROUTE_ENV_KWARGS, "route-distillation", source, env_id=env_id,
                           extra_config={**record, "env_wrapper": {"route": executor.to_dict()},
                                         "deterministic": True})
