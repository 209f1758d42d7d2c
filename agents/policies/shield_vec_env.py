"""The predictive safety shield inside a Stable-Baselines3 VecEnv (:class:`ShieldedVecEnv`), so that PPO learns the
residual with the shield in the loop (``train_ppo.py --shield``). A module of its own because it is the shield's one
part that needs Stable-Baselines3 (and so torch): :mod:`agents.policies.shield`, and every pickle-free policy under
it, import without them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnvWrapper

from agents.policies.shield import ShieldConfig, ShieldedPolicy
from redundant_avoid_env.config import config_of

__all__ = ["ShieldedVecEnv"]


class ShieldedVecEnv(VecEnvWrapper):  # type: ignore[misc]
    """A Stable-Baselines3 VecEnv whose actions (residuals at ``config.inner_residual_scale``) pass the shield before
    they reach ``venv`` (a residual-mode env at ``residual_scale = 2``): PPO trains the proposing policy."""

    def __init__(self, venv: Any, config: ShieldConfig | None = None) -> None:
        super().__init__(venv)
        self.shield = ShieldedPolicy(config_of(venv), None, config)
        self.shield.inner = self._stored_action
        self._obs: NDArray[np.float32] | None = None
        self._action: NDArray[np.float32] | None = None

    def _stored_action(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        assert self._action is not None
        return self._action

    def reset(self) -> NDArray[np.float32]:
        self._obs = self.venv.reset()
        return self._obs

    def step_async(self, actions: NDArray[np.float32]) -> None:
        if self._obs is None:
            raise RuntimeError("reset the env before stepping it")
        self._action = np.asarray(actions, dtype=np.float32)
        self.venv.step_async(self.shield(self._obs))

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs
        return obs, rewards, dones, infos
