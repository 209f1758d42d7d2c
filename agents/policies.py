"""Policies by name for the evaluation scripts: ``baseline``, ``random`` or a saved SB3 model.

Each resolves to a batched ``predict(observations) -> actions`` and the env keyword arguments the policy needs
(its action mode and, for a model, what it was trained with). The episode set (scenario, obstacles, time limit)
is the evaluation's, never the policy's: every policy runs on the same episodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation import PredictFn

#: The policies known by name; anything else must be the path of a saved model.
POLICY_NAMES = ("baseline", "look_ahead_filter", "random")
#: Env arguments that belong to the policy (a model only works with the ones it was trained with).
POLICY_ENV_KEYS = ("action_mode", "residual_scale", "residual_gate", "controller", "max_joint_speed", "link_lengths",
                   "n_obstacles", "link_features")


@dataclass
class ResolvedPolicy:
    name: str
    predict: PredictFn
    env_kwargs: dict[str, Any] = field(default_factory=dict)


def resolve_policy(spec: str, seed: int = 0) -> ResolvedPolicy:
    """``baseline`` (the analytic controller: residual mode, zero action), ``look_ahead_filter`` (the controller plus
    the hand-written one-step safety filter of :mod:`agents.look_ahead_filter`), ``random`` (uniform joint velocities,
    seeded) or a path to a saved model (``.zip`` or a run folder from ``scripts/train_ppo.py``)."""
    if spec == "baseline":
        return ResolvedPolicy("baseline", _zeros, {"action_mode": "residual"})
    if spec == "look_ahead_filter":
        from agents.look_ahead_filter import ENV_KWARGS, LookAheadFilterPolicy

        return ResolvedPolicy("look_ahead_filter", LookAheadFilterPolicy(), dict(ENV_KWARGS))
    if spec == "random":
        rng = np.random.default_rng(seed)

        def random_actions(observation: np.ndarray) -> np.ndarray:
            return rng.uniform(-1.0, 1.0, (observation.shape[0], 6)).astype(np.float32)

        return ResolvedPolicy("random", random_actions, {"action_mode": "joint_velocity"})
    path = Path(spec)
    if not path.exists():
        raise ValueError(f"policy must be one of {POLICY_NAMES} or a path to a saved model, got {spec!r} (not found)")
    from agents.training import load_policy

    model, normalizer, config = load_policy(path)
    trained = dict(config.get("env_kwargs") or {})
    if "action_mode" not in trained and "action_mode" in config:
        trained["action_mode"] = config["action_mode"]
    if "action_mode" not in trained:
        raise ValueError(f"{spec}: no config.json with the model's action_mode next to it; train it with "
                         "scripts/train_ppo.py, which writes one")
    env_kwargs = {key: trained[key] for key in POLICY_ENV_KEYS if key in trained}

    def model_actions(observation: np.ndarray) -> np.ndarray:
        obs = normalizer.normalize_obs(observation) if normalizer is not None else observation
        action, _ = model.predict(obs, deterministic=True)
        return np.asarray(action, dtype=np.float32)

    name = path.parent.name if path.name in ("model.zip", "best_model.zip") else path.stem
    return ResolvedPolicy(name, model_actions, env_kwargs)


def _zeros(observation: np.ndarray) -> np.ndarray:
    return np.zeros((observation.shape[0], 6), dtype=np.float32)
