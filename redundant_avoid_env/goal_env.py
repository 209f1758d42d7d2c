"""The goal-conditioned interface for hindsight experience replay (HER), as Gymnasium-Robotics' ``GoalEnv``.

``RedundantAvoidGoal-v0`` (level 0), ``RedundantAvoidGoalLevel1-v0``, ``RedundantAvoidGoalLevel2-v0`` and
``RedundantAvoidGoalLevel3-v0`` are the levels' tasks with a ``Dict`` observation:

| key | content | bounds |
|---|---|---|
| ``observation`` | the level's observation without its goal-dependent blocks ``goal`` and ``goal_offset`` | level's |
| ``achieved_goal`` | end-effector position (world units) | ``[-R, R]²`` |
| ``desired_goal`` | goal position (world units) | ``[-R, R]²`` |

HER relabels ``desired_goal`` in stored transitions, so ``observation`` must not depend on the goal: the goal and
goal-minus-end-effector blocks are left out (the policy sees both goals as inputs of their own and can form the
difference). Blocks that depend on the goal through the analytic controller's command (``residual`` mode's
``controller_command``, ``link_features``' look-ahead, ``obstacle_side_features``' goal bearing) are refused with a
``ValueError``.

The reward depends only on the goals and ``info`` (:meth:`GoalEnvFunctions.compute_reward`, vectorised):

| ``reward_type`` | reward |
|---|---|
| ``"sparse"`` | ``-1`` until the goal is reached, ``0`` there (``d < goal_tolerance``) |
| ``"dense"`` | ``-d``, the end-effector's distance to the goal |

minus ``collision_cost · info["cost"]`` (``cost`` is 1 on a step in collision). ``compute_terminated`` is
``d < goal_tolerance`` (or a collision if ``terminate_on_collision``), ``compute_truncated`` is ``False`` (the
registration's time limit truncates). ``info`` carries the level's keys (``is_success``, ``cost`` ...).

:class:`RedundantAvoidGoalVectorEnv` is the batched twin (``gym.make_vec(..., vectorization_mode=
"vector_entry_point")``): the same ``Dict`` observations, batched, from :class:`.RedundantAvoidVectorEnv`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces, utils
from gymnasium.vector import VectorEnv
from numpy.typing import NDArray

from . import validation
from .config import EnvConfig, build_config
from .env import RedundantAvoidEnv
from .task import ACTION_MODES
from .vector_env import RedundantAvoidVectorEnv

__all__ = ["GOAL_KEYS", "REWARD_TYPES", "GoalEnvFunctions", "GoalReward", "RedundantAvoidGoalEnv",
           "RedundantAvoidGoalVectorEnv", "goal_observation_space", "split_observation"]

REWARD_TYPES = ("sparse", "dense")
GOAL_KEYS = ("observation", "achieved_goal", "desired_goal")
#: Observation blocks that depend on the goal: left out of ``observation``.
GOAL_BLOCKS = ("goal", "goal_offset")


class GoalReward:
    """The goal-conditioned reward, termination and truncation: functions of the goals and ``info`` only."""

    def __init__(self, reward_type: str, collision_cost: float, goal_tolerance: float,
                 terminate_on_collision: bool) -> None:
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {REWARD_TYPES}, got {reward_type!r}")
        self.reward_type = reward_type
        self.collision_cost = validation.number_in_range("collision_cost", collision_cost, 0.0, 1000.0, True)
        self.goal_tolerance = float(goal_tolerance)
        self.terminate_on_collision = bool(terminate_on_collision)

    def distance(self, achieved_goal: Any, desired_goal: Any) -> NDArray[np.float64]:
        """``‖achieved − desired‖`` over the last axis; ``ValueError`` unless both are finite ``(..., 2)`` alike."""
        achieved = validation.real_array("achieved_goal", achieved_goal)
        desired = validation.real_array("desired_goal", desired_goal)
        if achieved.shape != desired.shape or achieved.ndim < 1 or achieved.shape[-1] != 2:
            raise ValueError(f"achieved_goal and desired_goal must have the same shape (..., 2), got "
                             f"{achieved.shape} and {desired.shape}")
        if not (np.all(np.isfinite(achieved)) and np.all(np.isfinite(desired))):
            raise ValueError("achieved_goal and desired_goal must be finite (no NaN or inf)")
        return np.linalg.norm(achieved - desired, axis=-1)

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> NDArray[np.float64] | float:
        distance = self.distance(achieved_goal, desired_goal)
        base = -(distance >= self.goal_tolerance).astype(np.float64) if self.reward_type == "sparse" else -distance
        reward = base - self.collision_cost * info_values(info, "cost", distance.shape)
        return float(reward) if reward.ndim == 0 else reward

    def compute_terminated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> NDArray[np.bool_] | bool:
        distance = self.distance(achieved_goal, desired_goal)
        done = distance < self.goal_tolerance
        if self.terminate_on_collision:
            done = done | (info_values(info, "cost", distance.shape) > 0)
        return bool(done) if done.ndim == 0 else done

    def compute_truncated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> NDArray[np.bool_] | bool:
        distance = self.distance(achieved_goal, desired_goal)
        out = np.zeros(distance.shape, dtype=bool)
        return False if out.ndim == 0 else out


def info_values(info: Any, key: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``info[key]`` as floats of ``shape``: from one dict (a number, or an array of ``shape``) or from a
    sequence of per-sample dicts (SB3's ``HerReplayBuffer`` passes an array of them); missing: zeros."""
    if info is None:
        return np.zeros(shape)
    if isinstance(info, Mapping):
        value = np.asarray(info.get(key, 0.0), dtype=np.float64)
    elif isinstance(info, (Sequence, np.ndarray)):
        rows = list(info)
        if not all(isinstance(row, Mapping) for row in rows):
            raise ValueError("info must be a dict, None or a sequence of dicts")
        value = np.array([float(row.get(key, 0.0)) for row in rows], dtype=np.float64)
    else:
        raise ValueError(f"info must be a dict, None or a sequence of dicts, got {type(info).__name__}")
    try:
        return np.broadcast_to(value.reshape(shape) if value.size == int(np.prod(shape)) else value, shape)
    except ValueError:
        raise ValueError(f"info[{key!r}] has shape {value.shape}, the goals' batch shape is {shape}") from None


def check_goal_config(config: EnvConfig) -> None:
    """``ValueError`` for settings whose observation depends on the goal beyond the left-out blocks."""
    if config.action_mode == "residual":
        allowed = [mode for mode in ACTION_MODES if mode != "residual"]
        raise ValueError(f"the goal-conditioned env needs action_mode in {allowed}: residual mode observes the "
                         "controller's goal-dependent command")
    for name in ("link_features", "obstacle_side_features"):
        if getattr(config, name):
            raise ValueError(f"the goal-conditioned env needs {name}=False: those features depend on the goal")


def goal_observation_space(config: EnvConfig) -> spaces.Dict:
    """The ``Dict`` observation space of ``config``'s goal-conditioned env."""
    layout = config.observation_layout
    low, high = layout.bounds()
    keep = _kept_indices(config)
    reach = float(config.arm.reach)
    goal_box = spaces.Box(-reach, reach, (2,), np.float32)
    return spaces.Dict({
        "observation": spaces.Box(low[keep].astype(np.float32), high[keep].astype(np.float32), dtype=np.float32),
        "achieved_goal": goal_box,
        "desired_goal": goal_box,
    })


def _kept_indices(config: EnvConfig) -> NDArray[np.int64]:
    layout = config.observation_layout
    drop = np.concatenate([np.arange(layout.size)[layout.slices[name]] for name in GOAL_BLOCKS])
    return np.setdiff1d(np.arange(layout.size), drop)


def split_observation(flat: NDArray[np.float32], keep: NDArray[np.int64], achieved: NDArray[np.float64],
                      desired: NDArray[np.float64]) -> dict[str, NDArray[np.float32]]:
    """The ``Dict`` observation of flat observations ``(..., D)`` and the goals ``(..., 2)`` (world units)."""
    return {"observation": np.ascontiguousarray(flat[..., keep], dtype=np.float32),
            "achieved_goal": np.asarray(achieved, dtype=np.float32).copy(),
            "desired_goal": np.asarray(desired, dtype=np.float32).copy()}


class GoalEnvFunctions:
    """GoalEnv's three functions of the goals and ``info``, delegated to the env's :class:`GoalReward` (one
    definition for the single and the vector env; vectorised over leading dimensions)."""

    goal_reward: GoalReward

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """Reward of ``achieved_goal`` for ``desired_goal`` (both ``(..., 2)``) and ``info``, vectorised."""
        return self.goal_reward.compute_reward(achieved_goal, desired_goal, info)

    def compute_terminated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """Whether the goal is reached (and, under ``terminate_on_collision``, the step collided), vectorised."""
        return self.goal_reward.compute_terminated(achieved_goal, desired_goal, info)

    def compute_truncated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """Always ``False``: the time limit is the registered ``max_episode_steps``' (a wrapper's), vectorised."""
        return self.goal_reward.compute_truncated(achieved_goal, desired_goal, info)


class RedundantAvoidGoalEnv(GoalEnvFunctions, RedundantAvoidEnv):
    """A level of ``RedundantAvoid`` as a goal-conditioned env (module docstring): ``Dict`` observations and
    ``compute_reward`` / ``compute_terminated`` / ``compute_truncated`` of the goals and ``info``.

    Args (besides the level's): ``reward_type`` (``"sparse"`` default, or ``"dense"``) and ``collision_cost``
    (>= 0, default 1.0: a step in collision costs as much as a step away from the goal under the sparse reward).
    """

    def __init__(self, render_mode: str | None = None, config: EnvConfig | None = None, reward_type: str = "sparse",
                 collision_cost: float = 1.0, **settings: Any) -> None:
        config = build_config(config, settings)
        check_goal_config(config)
        self.goal_reward = GoalReward(reward_type, collision_cost, config.goal_tolerance,
                                      config.terminate_on_collision)
        super().__init__(render_mode=render_mode, config=config)
        utils.EzPickle.__init__(self, render_mode=render_mode, reward_type=reward_type,
                                collision_cost=self.goal_reward.collision_cost, **config.to_kwargs())
        self._keep = _kept_indices(config)
        self.observation_space = goal_observation_space(config)

    def _goal_observation(self, flat: NDArray[np.float32]) -> dict[str, NDArray[np.float32]]:
        return split_observation(flat, self._keep, self.task.positions[0, -1], self.task.goal[0])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, NDArray[np.float32]], dict[str, Any]]:
        flat, info = super().reset(seed=seed, options=options)
        return self._goal_observation(flat), info

    def step(self, action: Any) -> tuple[dict[str, NDArray[np.float32]], float, bool, bool, dict[str, Any]]:
        flat, _, terminated, _, info = super().step(action)
        observation = self._goal_observation(flat)
        # The reward is the goal function of the float32 goals returned, so HER's relabelling of a stored
        # transition with its own goal gives the same number. The termination is the level's (float64 distance);
        # compute_terminated agrees with it except where float32 rounding moves a distance across the tolerance.
        reward = self.compute_reward(observation["achieved_goal"], observation["desired_goal"], info)
        return observation, float(reward), bool(terminated), False, info



class RedundantAvoidGoalVectorEnv(GoalEnvFunctions, VectorEnv):
    """``num_envs`` goal-conditioned envs stepped by :class:`.RedundantAvoidVectorEnv` (its arguments, plus
    ``reward_type`` and ``collision_cost``): batched ``Dict`` observations, the same autoreset modes (``SAME_STEP``:
    ``infos["final_obs"]`` is a batched ``Dict`` too) and ``compute_reward`` over the batch."""

    metadata = RedundantAvoidVectorEnv.metadata

    def __init__(self, num_envs: int = 1, reward_type: str = "sparse", collision_cost: float = 1.0,
                 config: EnvConfig | None = None, **kwargs: Any) -> None:
        vector_keys = ("max_episode_steps", "render_mode", "render_env_indices", "autoreset_mode")
        vector_args = {key: kwargs.pop(key) for key in vector_keys if key in kwargs}
        config = build_config(config, kwargs)
        check_goal_config(config)
        self.goal_reward = GoalReward(reward_type, collision_cost, config.goal_tolerance,
                                      config.terminate_on_collision)
        self.env = RedundantAvoidVectorEnv(num_envs, config=config, **vector_args)
        self.config = config
        self.num_envs = self.env.num_envs
        self.metadata = self.env.metadata
        self.render_mode = self.env.render_mode
        self._keep = _kept_indices(config)
        self.single_action_space = self.env.single_action_space
        self.action_space = self.env.action_space
        self.single_observation_space = goal_observation_space(config)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)

    def _observe(self, flat: NDArray[np.float32]) -> dict[str, NDArray[np.float32]]:
        task = self.env.task
        return split_observation(flat, self._keep, task.positions[:, -1], task.goal)

    def reset(self, *, seed: Any = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, NDArray[np.float32]], dict[str, Any]]:
        flat, info = self.env.reset(seed=seed, options=options)
        return self._observe(flat), info

    def step(self, actions: Any) -> tuple[dict[str, NDArray[np.float32]], NDArray[np.float64], NDArray[np.bool_],
                                          NDArray[np.bool_], dict[str, Any]]:
        flat, _, terminated, truncated, infos = self.env.step(actions)
        task = self.env.task
        achieved = task.positions[:, -1].astype(np.float32)
        desired = task.goal.astype(np.float32)
        final_mask = infos.get("_final_obs")
        if final_mask is not None:
            # SAME_STEP restarted the rows that ended: their stepped goals are those of the final observation
            # (end-effector and goal blocks, / R; exact to float32, and the goals are float32 anyway).
            layout, reach = self.config.observation_layout, np.float32(self.config.arm.reach)
            final_flat = infos["final_obs"]
            achieved[final_mask] = final_flat[final_mask][:, layout.slices["end_effector"]] * reach
            desired[final_mask] = final_flat[final_mask][:, layout.slices["goal"]] * reach
            final = split_observation(final_flat, self._keep, achieved, desired)
            infos["final_obs"] = final
            observation = self._observe(flat)
        else:
            observation = split_observation(flat, self._keep, achieved, desired)
        reward = np.asarray(self.goal_reward.compute_reward(achieved, desired, {"cost": infos["cost"]}))
        # Rows restarting this step (NEXT_STEP) were not stepped: reward 0, as in the level's vector env. The
        # termination is the level's own (the autoreset follows it); compute_terminated agrees with it except
        # where float32 rounding moves a distance across the tolerance.
        reward = np.where(infos.get("_cost", np.ones(self.num_envs, dtype=bool)), reward, 0.0)
        return observation, reward, terminated, truncated, infos

    def render(self) -> Any:
        return self.env.render()

    def close_extras(self, **kwargs: Any) -> None:
        self.env.close()


#: The goal-conditioned ids of the levels: ``(goal id, level id, reward_threshold)``. The thresholds are the
#: analytic controller's mean return under the default reward (sparse, ``collision_cost`` 1) on the level, 1000
#: episodes (seed 123, 50 sub-envs), rounded down: -18.8, -119.4 and -62.8 (level 1's controller often stalls
#: in front of the obstacle until the time limit); level 3's, added later, -161.4 (its trap stalls the controller
#: for most of its episodes), summed from this module's ``GoalReward`` over the level's vector env in residual mode
#: (a zero action is the controller; ``SAME_STEP`` autoreset). That sum gives -19.8, -120.0 and -63.8 on the
#: first three, within one step of the figures above, so the four thresholds are on one scale.
GOAL_LEVEL_IDS = (("RedundantAvoidGoal-v0", "RedundantAvoid-v0", -19.0),
                  ("RedundantAvoidGoalLevel1-v0", "RedundantAvoidLevel1-v0", -120.0),
                  ("RedundantAvoidGoalLevel2-v0", "RedundantAvoidLevel2-v0", -63.0),
                  ("RedundantAvoidGoalLevel3-v0", "RedundantAvoidLevel3-v0", -162.0))


def register_goal_envs(levels: Mapping[str, Any], heading: str) -> None:
    """Register the goal-conditioned twin of each level of ``levels`` (its arguments and time limit)."""
    from gymnasium.envs.registration import register, registry

    for goal_id, level_id, threshold in GOAL_LEVEL_IDS:
        if goal_id in registry or level_id not in levels:
            continue
        level = levels[level_id]
        register(id=goal_id, entry_point="redundant_avoid_env.goal_env:RedundantAvoidGoalEnv",
                 vector_entry_point="redundant_avoid_env.goal_env:RedundantAvoidGoalVectorEnv",
                 max_episode_steps=level.max_episode_steps, reward_threshold=threshold, kwargs=dict(level.kwargs),
                 disable_env_checker=True)
        registry[goal_id].namespace = heading
