"""Warm start of a PPO policy by behaviour cloning of a teacher policy, before PPO fine-tunes it.

:func:`imitate` runs the teacher in the (possibly ``VecNormalize``-wrapped) training env, then regresses the
PPO actor's mean action on the teacher's actions and its value head on the discounted returns of those rollouts,
so that the first PPO updates start from the teacher's behaviour with a value function that fits it. The
exploration noise (``log_std``) is left as configured. ``scripts/train_ppo.py --imitate look_ahead_filter`` uses
it; the run's ``config.json`` records the statistics it returns.

From recorded demonstrations instead (:mod:`agents.training.demonstrations`: the planner, across processes):
:func:`imitate_demonstrations` fits a residual policy on the planner's residual actions or a direct
(``joint_velocity``) policy on the commands it applied, and :func:`clone_teacher` runs the whole warm start —
behaviour cloning, then ``dagger_rounds`` of DAgger (the clone acts, the planner labels the states it visits,
the aggregated set is fitted again) — before PPO fine-tunes the clone (``train_ppo.py --imitate planner
--dagger N``). :func:`fit_policy` is the regression both use.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

Teacher = Callable[[np.ndarray], np.ndarray]

__all__ = ["Teacher", "clone_teacher", "fit_policy", "imitate", "imitate_demonstrations"]


def _discounted_returns(rewards: np.ndarray, dones: np.ndarray, gamma: float) -> np.ndarray:
    """``(T, N)`` returns of each step to its episode's end (the unfinished tail is cut at ``T``)."""
    returns = np.zeros_like(rewards)
    running = np.zeros(rewards.shape[1])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * running * (1.0 - dones[t])
        returns[t] = running
    return returns


def imitate(
    model: PPO,
    env: VecEnv,
    teacher: Teacher,
    n_steps: int,
    epochs: int = 30,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    seed: int = 0,
    collect_env: VecEnv | None = None,
) -> dict[str, Any]:
    """Clone ``teacher`` (raw observations -> actions) into ``model``'s policy; returns fit statistics.

    Args:
        model: the PPO model (``MlpPolicy`` with a Gaussian action distribution).
        env: its training env; if it is a ``VecNormalize``, its running statistics are updated by the teacher's
            rollouts and the teacher sees the original observations.
        teacher: batched policy on raw observations.
        n_steps: env steps (over all sub-envs) of teacher rollouts.
        epochs, batch_size, learning_rate: of the Adam regression.
        seed: of the minibatch shuffling.
        collect_env: run the teacher here instead (an unnormalized env with the same observation, e.g. with more
            sub-envs for speed); ``env``'s normalization statistics are then updated with what it saw.
    """
    rollout_env = collect_env if collect_env is not None else env
    if n_steps < rollout_env.num_envs:
        raise ValueError(f"n_steps must be >= the number of sub-envs ({rollout_env.num_envs}), got {n_steps}")
    normalizer = env if isinstance(env, VecNormalize) else None
    wrapped = normalizer if collect_env is None else None  # the env whose steps go through the normalizer
    obs = rollout_env.reset()
    raw_obs, actions, rewards, dones = [], [], [], []
    for _ in range(n_steps // rollout_env.num_envs):
        raw = wrapped.get_original_obs() if wrapped is not None else obs
        action = np.asarray(teacher(raw), dtype=np.float32)
        raw_obs.append(np.array(raw, copy=True))
        actions.append(action)
        obs, reward, done, _infos = rollout_env.step(action)
        rewards.append(wrapped.get_original_reward() if wrapped is not None else reward)
        dones.append(done.astype(np.float64))
    raw_all = np.stack(raw_obs)  # (T, N, obs_dim)
    if normalizer is not None and collect_env is not None and normalizer.training:
        normalizer.obs_rms.update(raw_all.reshape(-1, raw_all.shape[-1]))
    returns = _discounted_returns(np.stack(rewards).astype(np.float64), np.stack(dones), float(model.gamma))
    inputs = raw_all.reshape(-1, raw_all.shape[-1])
    if normalizer is not None:
        inputs = normalizer.normalize_obs(inputs)
    targets = np.concatenate(actions)
    returns = returns.reshape(-1)
    # Most states need no correction: keep every state where the teacher acts and as many others, so the
    # regression is not dominated by zeros.
    rng = np.random.default_rng(seed)
    acting = np.flatnonzero(np.any(targets != 0.0, axis=1))
    idle = np.flatnonzero(~np.any(targets != 0.0, axis=1))
    keep = np.concatenate((acting, rng.choice(idle, size=min(idle.size, max(acting.size, 1)), replace=False)))

    fit = fit_policy(model, inputs[keep], targets[keep], inputs, returns, epochs=epochs, batch_size=batch_size,
                     learning_rate=learning_rate, seed=seed)
    action_loss, value_loss = fit["action_mse"], fit["value_mse"]
    n_a = int(keep.size)
    y = targets[keep]
    return {
        "teacher_steps": int(inputs.shape[0]),
        "fitted_states": int(n_a),
        "acting_states": int(acting.size),
        "epochs": epochs,
        "batch_size": batch_size,
        "action_mse": float(action_loss),
        "zero_action_mse": float(np.mean(y ** 2)),
        "value_mse": float(value_loss),
        "mean_abs_target": float(np.mean(np.abs(targets[acting]))) if acting.size else 0.0,
    }


def fit_policy(
    model: PPO,
    inputs: np.ndarray,
    targets: np.ndarray,
    value_inputs: np.ndarray | None = None,
    returns: np.ndarray | None = None,
    epochs: int = 30,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    seed: int = 0,
    value_weight: float = 0.01,
) -> dict[str, float]:
    """Regress ``model``'s mean action on ``targets`` at the (already normalized) ``inputs`` and, if given, its
    value on ``returns`` at ``value_inputs`` (Adam, minibatches of ``batch_size``, ``epochs`` passes over the
    actions); the weights continue from where they are. Returns the final ``action_mse`` and ``value_mse``."""
    if inputs.shape[0] != targets.shape[0] or inputs.shape[0] == 0:
        raise ValueError(f"inputs and targets must have the same number (> 0) of rows, got {inputs.shape[0]} and "
                         f"{targets.shape[0]}")
    if inputs.shape[1] != int(np.prod(model.observation_space.shape)):
        raise ValueError(f"inputs have {inputs.shape[1]} entries, the policy takes {model.observation_space.shape}")
    policy = model.policy
    device = policy.device
    x = th.as_tensor(np.asarray(inputs), dtype=th.float32, device=device)
    y = th.as_tensor(np.asarray(targets), dtype=th.float32, device=device)
    with_value = value_inputs is not None and returns is not None
    x_all = th.as_tensor(np.asarray(value_inputs if with_value else inputs), dtype=th.float32, device=device)
    v_all = th.as_tensor(np.asarray(returns if with_value else np.zeros(len(inputs))), dtype=th.float32,
                         device=device)
    actor = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    critic = [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]
    optimizer = th.optim.Adam([{"params": actor}, {"params": critic}], lr=learning_rate)
    generator = th.Generator().manual_seed(seed)

    def losses(index_a: th.Tensor, index_v: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        mean = policy.get_distribution(x[index_a]).distribution.mean
        value = policy.predict_values(x_all[index_v]).flatten()
        return th.mean((mean - y[index_a]) ** 2), th.mean((value - v_all[index_v]) ** 2)

    policy.set_training_mode(True)
    n_a, n_v = x.shape[0], x_all.shape[0]
    batches = max(1, n_a // batch_size)
    for _ in range(epochs):
        order_a = th.randperm(n_a, generator=generator)
        order_v = th.randint(0, n_v, (batches * batch_size,), generator=generator)
        for b in range(batches):
            index_a = order_a[b * batch_size:(b + 1) * batch_size]
            index_v = order_v[b * batch_size:(b + 1) * batch_size]
            action_loss, value_loss = losses(index_a, index_v)
            optimizer.zero_grad()
            (action_loss + (value_weight * value_loss if with_value else 0.0 * value_loss)).backward()
            optimizer.step()
    policy.set_training_mode(False)
    with th.no_grad():
        sample = th.arange(min(n_a, 65536))
        action_loss, value_loss = losses(sample, th.arange(min(n_v, 65536)))
    return {"action_mse": float(action_loss), "value_mse": float(value_loss) if with_value else float("nan")}


def imitate_demonstrations(
    model: PPO,
    env: VecEnv,
    demos: Any,
    layout: Any,
    epochs: int = 30,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    seed: int = 0,
    update_normalizer: bool = True,
) -> dict[str, Any]:
    """Fit ``model`` (the ``env``'s PPO, residual or joint_velocity) on
    :class:`agents.training.demonstrations.Demonstrations` recorded in the collection env whose observation
    ``layout`` is given: a residual policy on the teacher's residual actions, a direct one on the commands it
    applied (its observation without the controller's command; a residual of scale ``s`` is fitted on
    ``clip((command − c) / s, −1, 1)``, the teacher's own action at ``s = 2``). If ``env`` is a training
    ``VecNormalize``, its statistics are first updated with the new states."""
    from agents.training.demonstrations import direct_observations
    from redundant_avoid_env.config import config_of

    config = config_of(env)
    action_mode = config.action_mode
    if action_mode == "residual":
        # The residual at the policy's own scale that applies the teacher's command (exactly, where it can).
        inputs = demos.observations
        controller = layout.controller_command(inputs)
        targets = np.clip((demos.commands - controller) / config.residual_scale, -1.0, 1.0).astype(np.float32)
    else:
        inputs, targets = direct_observations(demos.observations, layout), demos.commands
    normalizer = env if isinstance(env, VecNormalize) else None
    if normalizer is not None and normalizer.training and update_normalizer:
        normalizer.obs_rms.update(inputs.astype(np.float64))
    x = normalizer.normalize_obs(inputs) if normalizer is not None else inputs
    stats = fit_policy(model, x, targets, x, demos.returns, epochs=epochs, batch_size=batch_size,
                       learning_rate=learning_rate, seed=seed)
    stats.update(fitted_states=len(demos), zero_action_mse=float(np.mean(targets.astype(np.float64) ** 2)),
                 action_mode=action_mode)
    return stats


def clone_teacher(
    model: PPO,
    env: VecEnv,
    env_id: str,
    env_kwargs: dict[str, Any],
    teacher: str = "planner",
    episodes: int = 200,
    dagger_rounds: int = 0,
    dagger_episodes: int = 100,
    seed: int = 0,
    workers: int = 2,
    n_envs: int = 16,
    epochs: int = 30,
    dagger_epochs: int | None = None,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    teacher_fraction: float = 0.0,
    replan_tolerance: float = 0.1,
    min_replan_steps: int = 4,
    action_noise: float = 0.0,
    save_dir: str | Path | None = None,
    demos: Any = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Behaviour cloning of ``teacher`` on ``episodes`` demonstrations of the level ``env_id``, then
    ``dagger_rounds`` DAgger rounds of ``dagger_episodes`` each; returns the statistics of every round.

    ``env`` is the PPO model's training env (its action mode chooses residual or direct targets; a residual is
    fitted at the env's ``residual_scale``, 2 giving it the planner's full authority; no gate).
    ``min_replan_steps``, ``action_noise``, ``replan_tolerance``, ``teacher_fraction``: of
    :func:`agents.training.demonstrations.collect_demonstrations`. Collection seeds: ``seed + 10000 · r``
    for round ``r`` (0: the demonstrations). ``save_dir``: each round's data as ``round_{r}.npz`` and the clone
    after each round as an mlp-v1 folder ``clone_{r}/``. ``demos``: start from these demonstrations (e.g.
    loaded from a file) instead of collecting round 0.
    """
    from agents.policies.model_files import save_mlp_policy, sb3_to_mlp
    from agents.training.demonstrations import (
        Demonstrations,
        collect_demonstrations,
        collection_env_kwargs,
        level_policy_env_kwargs,
    )
    from redundant_avoid_env.config import EnvConfig, config_of

    config = config_of(env)
    mode = config.action_mode
    if mode == "residual" and config.residual_gate != "none":
        raise ValueError(f"cloning {teacher!r} into a residual policy needs residual_gate='none' (the gate would "
                         f"change what the clone's action does), got {config.residual_gate!r}")
    say = log or (lambda message: None)
    layout = EnvConfig(**collection_env_kwargs(env_id, env_kwargs)).observation_layout
    options = {k: v for k, v in env_kwargs.items() if k not in ("action_mode", "residual_scale", "residual_gate")}
    normalizer = env if isinstance(env, VecNormalize) else None
    policy_kwargs = level_policy_env_kwargs(env_id, env_kwargs)
    folder = Path(save_dir) if save_dir is not None else None
    started = time.time()
    rounds: list[dict[str, Any]] = []
    if demos is None:
        demos = collect_demonstrations(teacher, env_id, episodes, seed, workers, n_envs, options,
                                       action_noise=action_noise)
    if folder is not None:
        demos.save(folder / "round_0.npz")
    data = demos
    fit = imitate_demonstrations(model, env, demos, layout, epochs, batch_size, learning_rate, seed)
    rounds.append({"round": 0, "episodes": demos.n_episodes, "states": len(demos),
                   "collect_s": demos.meta.get("wall_time_s"), "teacher_success": demos.success_rate,
                   "teacher_collisions": demos.collision_rate, **fit, "wall_time_s": round(time.time() - started, 1)})
    say(f"round 0: {rounds[-1]}")
    for r in range(1, dagger_rounds + 1):
        clone = sb3_to_mlp(model, normalizer)
        if folder is not None:
            save_mlp_policy(folder / f"clone_{r - 1}", clone, policy_kwargs, trained_by="imitation",
                            source=f"clone after round {r - 1}", env_id=env_id)
        new = collect_demonstrations(teacher, env_id, dagger_episodes, seed + 10_000 * r, workers, n_envs, options,
                                     learner=clone, learner_mode=mode, learner_scale=config.residual_scale,
                                     teacher_fraction=teacher_fraction,
                                     replan_tolerance=replan_tolerance, min_replan_steps=min_replan_steps)
        if folder is not None:
            new.save(folder / f"round_{r}.npz")
        data = Demonstrations.concatenate([data, new])
        fit = imitate_demonstrations(model, env, data, layout, dagger_epochs or epochs, batch_size, learning_rate,
                                     seed + r, update_normalizer=False)
        rounds.append({"round": r, "episodes": new.n_episodes, "states": len(new), "aggregated_states": len(data),
                       "collect_s": new.meta.get("wall_time_s"), "learner_success": new.success_rate,
                       "learner_collisions": new.collision_rate, **fit,
                       "wall_time_s": round(time.time() - started, 1)})
        say(f"round {r}: {rounds[-1]}")
    if folder is not None:
        save_mlp_policy(folder / f"clone_{dagger_rounds}", sb3_to_mlp(model, normalizer), policy_kwargs,
                        trained_by="imitation", source=f"clone after round {dagger_rounds}", env_id=env_id)
    return {"teacher": teacher, "env_id": env_id, "episodes": episodes, "dagger_rounds": dagger_rounds,
            "dagger_episodes": dagger_episodes, "seed": seed, "workers": workers, "epochs": epochs,
            "dagger_epochs": dagger_epochs or epochs, "batch_size": batch_size, "learning_rate": learning_rate,
            "teacher_fraction": teacher_fraction, "replan_tolerance": replan_tolerance,
            "min_replan_steps": min_replan_steps, "action_noise": action_noise, "rounds": rounds,
            "wall_time_s": round(time.time() - started, 1)}
