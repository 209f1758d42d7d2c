"""Warm start of a PPO policy by behaviour cloning of a teacher policy, before PPO fine-tunes it.

:func:`imitate` runs the teacher in the (possibly ``VecNormalize``-wrapped) training env, then regresses the
PPO actor's mean action on the teacher's actions and its value head on the discounted returns of those rollouts,
so that the first PPO updates start from the teacher's behaviour with a value function that fits it. The
exploration noise (``log_std``) is left as configured. ``scripts/train_ppo.py --imitate look_ahead_filter`` uses
it; the run's ``config.json`` records the statistics it returns.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

Teacher = Callable[[np.ndarray], np.ndarray]

__all__ = ["imitate", "Teacher"]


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

    policy = model.policy
    device = policy.device
    x = th.as_tensor(inputs[keep], dtype=th.float32, device=device)
    y = th.as_tensor(targets[keep], dtype=th.float32, device=device)
    x_all = th.as_tensor(inputs, dtype=th.float32, device=device)
    v_all = th.as_tensor(returns, dtype=th.float32, device=device)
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
            (action_loss + 0.01 * value_loss).backward()
            optimizer.step()
    policy.set_training_mode(False)
    with th.no_grad():
        action_loss, value_loss = losses(th.arange(n_a), th.arange(min(n_v, 65536)))
    return {
        "teacher_steps": int(inputs.shape[0]),
        "fitted_states": int(n_a),
        "acting_states": int(acting.size),
        "epochs": epochs,
        "batch_size": batch_size,
        "action_mse": float(action_loss),
        "zero_action_mse": float(th.mean(y ** 2)),
        "value_mse": float(value_loss),
        "mean_abs_target": float(np.mean(np.abs(targets[acting]))) if acting.size else 0.0,
    }
