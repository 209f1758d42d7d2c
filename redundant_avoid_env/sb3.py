"""Stable-Baselines3 ``VecEnv`` over :class:`~redundant_avoid_env.vector_env.RedundantAvoidVectorEnv`.

``PPO("MlpPolicy", RedundantAvoidSB3VecEnv(num_envs=16))`` trains on the batched kernels directly (no
process or Python loop per sub-env). SB3 expects same-step autoreset: the adapter builds its vector env with
``autoreset_mode=AutoresetMode.SAME_STEP`` (whatever the vector env's default), so done sub-envs get
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` as with SB3's own ``DummyVecEnv``.
Wrap it in SB3's ``VecMonitor(venv, info_keywords=...)`` for episode statistics.

stable-baselines3 is an optional dependency (``pip install redundant-avoid[train]``); it is imported here only.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "redundant_avoid_env.sb3 needs stable-baselines3: pip install 'redundant-avoid[train]'"
    ) from error

from . import validation
from .vector_env import RedundantAvoidVectorEnv

#: Per-step info keys copied into SB3's per-env info dicts by default (episode-level ones are cumulative).
DEFAULT_INFO_KEYS = (
    "is_success",
    "goal_reached",
    "is_collision",
    "cost",
    "n_collisions",
    "collided",
    "min_clearance",
    "episode_min_clearance",
    "goal_distance",
    "path_length",
)


class RedundantAvoidSB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` that steps ``num_envs`` arms at once.

    Args:
        num_envs: number of sub-envs.
        info_keys: info entries to copy into each sub-env's info dict (``None``: every key; costs more).
        vector_env: an existing :class:`RedundantAvoidVectorEnv` to wrap instead of building one; it must have
            been built with ``autoreset_mode=AutoresetMode.SAME_STEP``.
        **env_kwargs: keyword arguments of :class:`RedundantAvoidVectorEnv` / ``RedundantAvoid-v0`` (not
            ``autoreset_mode``: SB3's semantics need ``SAME_STEP``).
    """

    def __init__(
        self,
        num_envs: int = 1,
        info_keys: Sequence[str] | None = DEFAULT_INFO_KEYS,
        vector_env: RedundantAvoidVectorEnv | None = None,
        **env_kwargs: Any,
    ) -> None:
        if "autoreset_mode" in env_kwargs:
            raise ValueError("autoreset_mode is not an argument of RedundantAvoidSB3VecEnv: SB3's VecEnv semantics "
                             "(terminal_observation) need AutoresetMode.SAME_STEP, which it always uses")
        if vector_env is None:
            vector_env = RedundantAvoidVectorEnv(num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP,
                                                 **env_kwargs)
        elif vector_env.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(f"vector_env must use autoreset_mode=AutoresetMode.SAME_STEP for SB3, got "
                             f"{vector_env.autoreset_mode}")
        self.venv = vector_env
        self.render_mode = self.venv.render_mode
        super().__init__(self.venv.num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self.info_keys = None if info_keys is None else tuple(info_keys)
        self._actions: np.ndarray | None = None
        self._seeds: list[int | None] = [None] * self.num_envs
        self._options: dict[str, Any] = {}

    # -- SB3 VecEnv API ------------------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        seeds = None if all(s is None for s in self._seeds) else self._seeds
        observation, _ = self.venv.reset(seed=seeds, options=self._options or None)
        self._seeds = [None] * self.num_envs
        self._options = {}
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return observation

    def seed(self, seed: int | None = None) -> Sequence[None | int]:  # type: ignore[override]
        """Seeds used at the next ``reset()``: sub-env ``i`` gets ``seed + i`` (SB3's convention)."""
        if seed is None:
            return [None] * self.num_envs
        self._seeds = [seed + i for i in range(self.num_envs)]
        return list(self._seeds)

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Reset options for the next ``reset()`` (a dict shared by all sub-envs, or one per sub-env)."""
        if options is None:
            self._options = {}
        elif isinstance(options, list):
            self._options = {"env_options": options}
        else:
            self._options = dict(options)

    def step_async(self, actions: np.ndarray) -> None:
        # Checked here, so that a bad action (None too) is a ValueError and no action is left pending.
        self._actions = validation.check_action(actions, self.venv.action_space.shape, "actions")

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise ValueError("step_async(actions) must be called before step_wait()")
        observation, reward, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        done = terminated | truncated
        # SB3's info of an ended sub-env is its last step's (DummyVecEnv's), Gymnasium's is in final_info.
        final = infos.get("final_info", {})
        keys = [k for k in dict.fromkeys([*infos, *final]) if not k.startswith("_") and k not in ("final_obs",
                                                                                                   "final_info")]
        if self.info_keys is not None:
            keys = [k for k in keys if k in self.info_keys]
        columns = {k: infos[k].tolist() for k in keys if k in infos}
        final_columns = {k: final[k].tolist() for k in keys if k in final}
        info_list: list[dict[str, Any]] = [
            {k: source[k][i] for k in keys if k in source}
            for i, source in enumerate(final_columns if ended else columns for ended in done.tolist())
        ]
        for i in np.flatnonzero(done):
            info_list[i]["terminal_observation"] = infos["final_obs"][i]
            info_list[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return observation, reward.astype(np.float32), done, info_list

    def close(self) -> None:
        self.venv.close()

    def render(self, mode: str | None = None) -> np.ndarray | None:
        frames = self.venv.render()
        return None if frames is None else frames[0]

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(frames)

    # -- attribute access, as SB3 wrappers expect ------------------------------------------------------
    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name) if attr_name != "render_mode" else self.render_mode
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]
