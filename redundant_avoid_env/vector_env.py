"""``RedundantAvoidVectorEnv``: ``N`` arms stepped at once by the batched numpy kernels.

``gym.make_vec("RedundantAvoid-v0", num_envs=N, vectorization_mode="vector_entry_point")`` builds it. Sub-env ``i``
is the same episode stream as a single ``RedundantAvoid-v0`` seeded with ``seed + i``: each sub-env owns its
``np_random`` and only its resets draw from it, so observations, rewards and infos agree to floating-point noise.

Autoreset: ``AutoresetMode.SAME_STEP``. When sub-env ``i`` terminates or truncates in ``step``, the returned
observation is already the first one of its next episode; the last observation and the step's info are in
``infos["final_obs"]`` (``(N, obs_dim)`` float32, valid where ``infos["_final_obs"]``) and ``infos["final_info"]``
(a dict of ``(N, ...)`` arrays with ``_key`` masks). The top-level info arrays are those of the step just taken for
every sub-env (also the finished ones), plus ``infeasible_draws`` of the episodes the autoreset started.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from numpy.typing import NDArray

from . import validation
from .controller import ControllerConfig
from .env import DEFAULT_SPEED_RANGE, EnvSettings, reward_weights, scene_frame, validate_action
from .rendering import TRAIL_POINTS

#: Same as the registration's ``max_episode_steps``.
MAX_EPISODE_STEPS = 200


class RedundantAvoidVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~redundant_avoid_env.env.RedundantAvoidEnv` as one batched env.

    Args:
        num_envs: number of sub-envs ``N >= 1``.
        max_episode_steps: truncation length (the single env gets it from its registration's ``TimeLimit``).
        render_mode: ``None`` or ``"rgb_array"``; ``render()`` returns a tuple of frames of ``render_env_indices``.
        render_env_indices: the sub-envs to render (default: sub-env 0).
        other keyword arguments: exactly those of :class:`RedundantAvoidEnv`.

    ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i`` (a list seeds each one). ``reset(options=...)`` takes the
    single env's options, applied to every sub-env, or ``{"env_options": [dict | None, ...]}`` with one entry per
    sub-env; ``"reset_mask"`` (bool ``(N,)``) resets only some sub-envs.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str = "random",
        action_mode: str = "joint_velocity",
        residual_scale: float = 0.5,
        controller: ControllerConfig | dict[str, Any] | None = None,
        n_obstacles: int = 1,
        obstacle_speed_range: Sequence[float] = DEFAULT_SPEED_RANGE,
        obstacle_radius: float = 0.5,
        goal_tolerance: float = 0.1,
        terminate_on_collision: bool = False,
        max_joint_speed: float = 0.2,
        link_lengths: Sequence[float] = (2.0,) * 6,
        base_keepout: float = 1.0,
        workspace_half_width: float = 15.0,
        progress_weight: float = 1.0,
        success_reward: float = 10.0,
        collision_penalty: float = 2.0,
        action_penalty: float = 0.01,
        smoothness_penalty: float = 0.05,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        render_mode: str | None = None,
        render_env_indices: Sequence[int] = (0,),
        residual_gate: str = "none",
        proximity_penalty: float = 0.0,
        link_features: bool = False,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)) or (
            max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        indices = [int(i) for i in render_env_indices]
        if any(not 0 <= i < num_envs for i in indices) or not indices:
            raise ValueError(f"render_env_indices must be non-empty indices in [0, {num_envs - 1}], got {indices}")
        self.settings = EnvSettings(
            scenario, action_mode, residual_scale, controller, n_obstacles, obstacle_speed_range, obstacle_radius,
            goal_tolerance, terminate_on_collision, max_joint_speed, link_lengths, base_keepout, workspace_half_width,
            reward_weights(progress_weight, success_reward, collision_penalty, action_penalty, smoothness_penalty,
                           proximity_penalty),
            residual_gate, link_features,
        )
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = render_mode
        self.render_env_indices = indices
        self.task = self.settings.make_task(self.num_envs)
        n = self.settings.arm.n_joints
        self.single_action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        low, high = self.task.obs_low.astype(np.float32), self.task.obs_high.astype(np.float32)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self._generators: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._has_reset = False
        self._trails: dict[int, deque[NDArray[np.float64]]] = {i: deque(maxlen=TRAIL_POINTS) for i in indices}
        self._renderers: dict[int, Any] = {}
        self.closed = False

    # ------------------------------------------------------------------------------------------------------
    @property
    def np_random(self) -> np.random.Generator:  # type: ignore[override]
        return self._generators[0]

    @property
    def sub_env_generators(self) -> list[np.random.Generator]:
        """Each sub-env's random generator (the only source of randomness, used at resets)."""
        return self._generators

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        # Every row's seed and options are checked before any generator is replaced or drawn from, whatever the
        # reset_mask: a rejected reset leaves every sub-env (RNG and episode) as it was.
        seeds = validation.check_seeds(seed, self.num_envs)
        mask, per_env, options = validation.check_vector_options(options, self.num_envs, self._has_reset)
        for i in range(self.num_envs):
            label = f"options['env_options'][{i}]" if per_env is not None else "options"
            validation.labelled(label, self.settings.check_options, per_env[i] if per_env is not None else options)
            if per_env is None:
                break  # shared options: one check holds for every row
        for i, s in enumerate(seeds or ()):
            if s is not None:
                self._generators[i] = seeding.np_random(int(s))[0]
        rows = np.flatnonzero(mask)
        draws = [
            self.settings.draw_instance(self._generators[i], per_env[i] if per_env is not None else options)
            for i in rows
        ]
        self.task.load(rows, [instance for instance, _ in draws])
        self._has_reset = True
        for i in self._trails:
            if mask[i]:
                self._trails[i] = deque([self.task.positions[i, -1].copy()], maxlen=TRAIL_POINTS)
        rejected = np.zeros(self.num_envs, dtype=np.int64)
        rejected[rows] = [r for _, r in draws]
        info = {"infeasible_draws": rejected, "_infeasible_draws": mask.copy()}
        return self.task.observe(), info

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if not self._has_reset:
            raise gym.error.ResetNeeded("Call reset() before step().")
        action_array = validate_action(actions, (self.num_envs, self.settings.arm.n_joints))
        reward, terminated, step_info = self.task.step(action_array)
        truncated = (self.task.elapsed >= self.max_episode_steps) & ~terminated
        observation = self.task.observe()
        for i in self._trails:
            self._trails[i].append(self.task.positions[i, -1].copy())
        infos: dict[str, Any] = {}
        mask = np.ones(self.num_envs, dtype=bool)
        for key, value in step_info.items():
            infos[key] = value
            infos["_" + key] = mask
        done = terminated | truncated
        if np.any(done):
            rows = np.flatnonzero(done)
            infos["final_obs"] = observation.copy()
            infos["_final_obs"] = done.copy()
            infos["final_info"] = {**{k: v.copy() for k, v in step_info.items()},
                                   **{"_" + k: done.copy() for k in step_info}}
            draws = [self.settings.draw_instance(self._generators[i], None) for i in rows]
            self.task.load(rows, [instance for instance, _ in draws])
            observation[rows] = self.task.observe()[rows]
            rejected = np.zeros(self.num_envs, dtype=np.int64)
            rejected[rows] = [r for _, r in draws]
            infos["infeasible_draws"] = rejected  # of the episodes just started by the autoreset
            infos["_infeasible_draws"] = done.copy()
            for i in self._trails:
                if done[i]:
                    self._trails[i] = deque([self.task.positions[i, -1].copy()], maxlen=TRAIL_POINTS)
        return observation, reward, terminated, truncated, infos

    # ------------------------------------------------------------------------------------------------------
    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode: pass render_mode='rgb_array'.")
            return None
        if not self._has_reset:
            raise gym.error.ResetNeeded("Call reset() before render().")
        from .rendering import ArmRenderer

        frames = []
        for i in self.render_env_indices:
            if i not in self._renderers:
                self._renderers[i] = ArmRenderer(self.render_mode, render_fps=self.metadata["render_fps"])
            frames.append(self._renderers[i].render(scene_frame(self.task, i, np.array(self._trails[i]))))
        return tuple(frames)

    # Copies (deepcopy, pickle) continue every episode; renderers (pygame surfaces) are not copied, a copy makes its own.
    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_renderers": {}}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    def close_extras(self, **kwargs: Any) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers = {}

    def __repr__(self) -> str:
        return f"RedundantAvoidVectorEnv(num_envs={self.num_envs}, scenario={self.settings.scenario!r}, " \
               f"action_mode={self.settings.action_mode!r})"

