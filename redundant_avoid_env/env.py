"""``RedundantAvoid-v0``: a planar arm (six links by default) reaching a goal among moving circular obstacles."""

from __future__ import annotations

from collections import deque
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import utils
from numpy.typing import NDArray

from . import validation
from .config import (
    DEFAULT_SPEED_RANGE,
    EnvConfig,
    build_config,
    check_options,
    draw_checked,
    draw_instance,
    make_controller_config,
    scenario_code,
    scenario_codes,
)
from .info import EPISODE_INFO, PackedInfo, episode_block, reset_info, single_info
from .rendering import TRAIL_POINTS
from .rewards import REWARD_TABLE, reward_argument_rows, reward_formula
from .task import BatchedTask

__all__ = ["DEFAULT_SPEED_RANGE", "EnvConfig", "RedundantAvoidEnv", "check_options", "draw_checked",
           "draw_instance", "make_controller_config", "validate_action"]


class RedundantAvoidEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]], utils.EzPickle):
    """A planar arm (six links by default) must bring its end-effector to a goal while no link touches a circular
    obstacle.

    The arm (revolute joints, base fixed at the origin, zero configuration along +y, links of 2.0) is kinematic:
    the action sets joint velocities. Obstacles move at constant velocity and bounce off the workspace walls
    (and off a keep-out disc around the base). An analytic null-space controller (the project report's
    redundancy resolution, improved; see :mod:`redundant_avoid_env.controller`) runs every step: in
    ``residual`` mode the action is added to its command, in ``joint_velocity`` mode it is only reported.

    ## Action space

    ``Box(-1, 1, (n,), float32)``, ``n = len(link_lengths)`` joints (6 by default); ``end_effector`` mode:
    ``Box(-1, 1, (2,))``; ``end_effector_null_space`` mode: ``Box(-1, 1, (2 + n,))``. Finite actions outside
    ``[-1, 1]`` are clipped.

    | mode | joint velocity applied (rad per step) |
    |---|---|
    | ``joint_velocity`` | ``max_joint_speed · a`` |
    | ``residual`` | ``max_joint_speed · clip(c + residual_scale · a, -1, 1)`` |
    | ``end_effector`` | ``s · J⁺ (max_ee_speed · a)`` |
    | ``end_effector_null_space`` | ``s · J⁺ (max_ee_speed · a[:2]) + α (I − J⁺J)(max_joint_speed · a[2:])`` |

    with ``c`` the controller's command divided by ``max_joint_speed``, ``J⁺`` the damped pseudo-inverse of the
    end-effector jacobian (the controller's ``damping``) and ``s ≤ 1`` the one factor that keeps every joint within
    ``max_joint_speed`` (:mod:`~redundant_avoid_env.end_effector`). The ``end_effector`` mode commands a Cartesian
    end-effector velocity and does no obstacle avoidance: the agent must learn that. Its reward's ``action`` term
    is on the resolved joint command. ``end_effector_null_space`` adds a joint velocity through the null-space
    projector ``I − J⁺J`` (posture control that leaves the end-effector in place to first order), scaled by the
    largest ``α ≤ 1`` that keeps every joint within ``max_joint_speed``: the end-effector part has priority. It
    too does no obstacle avoidance; everything said of ``end_effector`` below holds for it.

    A zero action in ``residual`` mode reproduces the analytic controller exactly.

    ## Observation space

    One ``Box`` of float32 with finite bounds; positions are divided by the reach ``R`` (12 by default).
    ``K = n_obstacles`` slots; a slot without an obstacle is all zeros (its flag is 0). ``env.observation_layout``
    (:class:`~redundant_avoid_env.observation.ObservationLayout`) names these blocks, gives their slices and reads
    them back (joint angles, obstacles in world units, link features).

    | index | content | bounds |
    |---|---|---|
    | ``0 : n`` | ``cos q`` | [-1, 1] |
    | ``n : 2n`` | ``sin q`` | [-1, 1] |
    | ``2n : 2n+2`` | end-effector position / R | [-1, 1] |
    | ``2n+2 : 2n+4`` | goal position / R | [-1, 1] |
    | ``2n+4 : 2n+6`` | (goal − end-effector) / R | [-2, 2] |
    | ``2n+6+6k : +2`` | obstacle ``k`` centre − end-effector, / R | [-4, 4] |
    | ``+2 : +4`` | obstacle ``k`` velocity (per step) | [-1, 1] |
    | ``+4`` | obstacle ``k`` radius | [0, r_max] |
    | ``+5`` | obstacle ``k`` present (1) or padding (0) | {0, 1} |
    | next ``n`` | each link's clearance to the nearest obstacle, clipped | [-r_max, 5] |
    | next ``n`` (residual only) | controller command, normalized | [-1, 1] |
    | next ``n (n+2)`` (``link_features`` only) | per link ``i``, for its nearest obstacle: ``∂d_i/∂c_j`` for each joint ``j`` (clearance change per unit command), the clearance's rate of change from the obstacle's motion (< 0: closing in), the clearance one step ahead under the controller's command (``end_effector`` mode: under the normalized joint command the env applied on the last step, 0 after a reset, so that no controller output enters the observation; see :func:`~redundant_avoid_env.task.link_geometry_features`) | ``±R·max_joint_speed``, [-2, 2], [-r_max-1, 5] |
    | next ``1 + 3K`` (``obstacle_side_features`` only) | which way round each obstacle: the goal's bearing about the base relative to the end-effector's, ``wrap(θ_g − θ_e)/π``; per obstacle ``k`` its bearing ``wrap(θ_c − θ_e)/π``, its signed offset from the base–goal line and from the arm's nearest link, / R (see :func:`~redundant_avoid_env.kernels.obstacle_sides_row`) | [-1, 1], [-1, 1], [-2, 2], [-2, 2] |

    ## Rewards

    ``<reward formula>``, with ``c`` the normalized joint-velocity command and ``d_link`` each link's clearance
    (``proximity``, off by default, is a dense cost of near misses). Each term ``<term>`` is in ``info`` as
    ``reward_<term>``; the weights are the arguments ``<reward argument names>`` (one table,
    :data:`redundant_avoid_env.rewards.REWARD_TABLE`).

    ## Starting state

    ``scenario="random"``: a feasible instance of the ``strict`` protocol drawn from ``np_random`` — joints
    uniform in [-π, π), goal and obstacle centres uniform in [-10, 10]², rejected unless the goal is reachable with
    margin, the start is collision-free, and goal and base are clear of the obstacles; each obstacle moves in a
    random direction at a speed from ``obstacle_speed_range``. ``scenario="random_report"``: the report's Table-1
    distribution (integer-degree joints, goal and centre ``randint(-100, 100)/10``, one static obstacle of radius
    1.0, the report's collision distance), unfiltered, so some episodes are infeasible. A named scenario
    (``free``, ``arm_blocked``, ``on_path``, ``moving``, ``moving_crossing``, ``failure``) starts from the report's
    values.

    ``scenario="trap"`` (difficulty level 1, :func:`~redundant_avoid_env.scenarios.sample_trap_instance`): one
    obstacle of radius 0.5–1.0 placed *in the way* (on the base–goal line, on the end-effector's straight path, or
    across the arm's bend), further ones uniform as in ``strict``, filtered like ``strict``; static, or moving with
    ``scenario="trap_moving"``. ``scenario="crowded"`` (level 2, ``n_obstacles >= 3``,
    :func:`~redundant_avoid_env.scenarios.sample_crowded_instance`): *every* obstacle placed in the way, all moving
    and bouncing, the start clear by 1.0. ``scenario="drift"`` (level 3,
    :func:`~redundant_avoid_env.scenarios.sample_drift_instance`): a slow obstacle in the way and slow drifters
    heading across the arm's routes, every one at ``obstacle_speed_range``, the start clear by 0.5.
    ``info["infeasible_draws"]`` counts the rejected draws.

    ## Difficulty levels

    ``RedundantAvoid-v0`` (level 0), ``RedundantAvoidLevel1-v0`` (``scenario="trap"``),
    ``RedundantAvoidLevel2-v0`` (``scenario="crowded"``, five obstacles at 0.05–0.3 per step, ``base_keepout=2.0``)
    and ``RedundantAvoidLevel3-v0`` (``scenario="drift"``, three obstacles at 0.01–0.03 per step), 200 steps each;
    their registered arguments and ``reward_threshold`` (the analytic controller's mean return on
    the level, 1000 seeded episodes, rounded down) are :data:`redundant_avoid_env.LEVELS`. Any argument may still be
    given to ``gym.make`` (e.g. ``action_mode="residual"``).

    ## Episode end

    Terminated when the end-effector is within ``goal_tolerance`` of the goal, or on a collision if
    ``terminate_on_collision``. Truncated after 200 steps (``max_episode_steps`` of the registration).

    ## Info

    | key | meaning |
    |---|---|
    | ``is_success`` | goal reached this step and no collision so far in the episode |
    | ``goal_reached`` | goal reached this step (collisions or not) |
    | ``is_collision``, ``cost`` | the arm intersects an obstacle this step (bool; 0/1 float) |
    | ``n_collisions``, ``collided`` | states in collision so far, the start included; any collision so far |
    | ``min_clearance``, ``episode_min_clearance`` | smallest link clearance now; over the episode so far |
    | ``goal_distance``, ``path_length`` | end-effector to goal; end-effector path so far |
    | ``critical_link``, ``lambda`` | link of the controller's critical point (-1: none), its priority ``λ`` |
    | ``controller_action`` | the controller's normalized command for the state the action was applied in |
    | ``reward_*`` | the reward terms above |
    | ``scenario`` | the episode's scenario, an integer code: its name is ``metadata["scenarios"][code]`` (:func:`~redundant_avoid_env.config.scenario_name`) |
    | ``infeasible_draws`` | infeasible draws the sampler rejected before the episode's instance |

    Every value is a NumPy number (``np.float64``, ``np.int64``; a flag a 0-d ``bool`` array) or array, none a
    string, so clients that batch ``info`` into tensors take it. ``reset`` returns ``scenario``,
    ``infeasible_draws``, ``goal_distance`` and ``min_clearance`` (a subset of every step's keys,
    :data:`~redundant_avoid_env.info.RESET_INFO_KEYS`).

    ## Arguments

    | argument | meaning | default |
    |---|---|---|
    | ``scenario`` | ``"random"``, ``"random_report"``, ``"trap"``, ``"trap_moving"``, ``"crowded"``, ``"drift"`` or a named scenario | ``"random"`` |
    | ``action_mode`` | ``"joint_velocity"``, ``"residual"``, ``"end_effector"`` or ``"end_effector_null_space"`` | ``"joint_velocity"`` |
    | ``max_ee_speed`` | end-effector modes: end-effector speed of a unit action, per step, in (0, 5] (the controller's ``ee_speed``) | 0.5 |
    | ``proximity_margin`` | clearance below which the ``proximity`` reward term penalizes a link, in (0, 5] | 0.2 |
    | ``residual_scale`` | weight of the action in residual mode, in (0, 2] | 0.5 |
    | ``controller`` | :class:`ControllerConfig` or a dict of its fields | defaults |
    | ``n_obstacles`` | obstacle slots ``K`` in [0, 8] (random scenario samples ``K`` obstacles) | 1 |
    | ``obstacle_speed_range`` | speed ``(lo, hi)`` per step, ``0 <= lo <= hi <= 1`` | (0.05, 0.2) |
    | ``obstacle_radius`` | radius of random obstacles, in (0, 3] | 0.5 |
    | ``goal_tolerance`` | success distance, in (0, 2] | 0.1 |
    | ``terminate_on_collision`` | end the episode on a collision | ``False`` |
    | ``max_joint_speed`` | rad per step of a unit action, in (0, π] | 0.2 |
    | ``link_lengths`` | the arm's links | (2.0,) × 6 |
    | ``base_keepout`` | margin of the base keep-out disc for moving obstacles, in [0, 10] | 1.0 |
    | ``workspace_half_width`` | obstacles bounce inside ``[-w, w]²`` | 15.0 |
    <reward arguments>
    | ``render_mode`` | ``None``, ``"human"`` or ``"rgb_array"`` | ``None`` |
    | ``residual_gate`` | ``"lambda"``: the residual is scaled by the controller's ``λ`` (0 far away); ``"look_ahead"``: by a gate open only where the controller's next step would bring a link within 0.2–0.6 of an obstacle | ``"none"`` |
    | ``link_features`` | append the per-link clearance gradients and look-ahead to the observation | ``False`` |
    | ``obstacle_side_features`` | append which way round each obstacle (bearings and signed offsets, see the observation table) | ``False`` |
    | ``config`` | an :class:`~.config.EnvConfig` instead of the arguments above (not with them) | ``None`` |

    ``reset(seed=..., options=...)``: ``options`` may hold ``scenario`` (for this episode) and any of ``q0 (n,)``,
    ``goal (2,)``, ``centers (K, 2)``, ``velocities (K, 2)``, ``radii (K,)`` to pin them.

    Rendering: ``rgb_array`` returns ``uint8 (600, 600, 3)`` and needs no display; ``human`` opens a pygame window
    and keeps ``render_fps``. ``close()`` may be called twice; rendering after ``close()`` reopens the renderer.

    A rejected ``reset`` (bad seed or options) leaves the RNG and the episode as they were, but ``step`` then raises
    ``gymnasium.error.ResetNeeded`` until a valid reset (the ``TimeLimit`` of ``gym.make`` has already restarted its
    count). ``copy.deepcopy`` and ``pickle`` mid-episode carry the whole state, ``np_random`` included.
    ``min_clearance`` values are ``+inf`` when no obstacle is active.

    ## Version History

    * v0 (unreleased changes keep the id): ``trap``/``trap_moving`` scenarios; ``EnvConfig`` and
      ``ObservationLayout``; strict input checks (real numbers only, damping 0 or in [1e-3, 1e3], link lengths in
      [1e-3, 1e3], moving obstacles inside their bounce box); ``ResetNeeded`` after a rejected reset; copies that
      continue; bounded render trail; registered with ``disable_env_checker=True`` (see the README) and
      ``reward_threshold=18.0``. The dynamics, rewards and observations are unchanged (bit-identical).
    * v0, ``RedundantAvoidLevel3-v0`` (new): the ``drift`` scenario, ``reward_threshold`` -6.0.
    * v0, ``RedundantAvoidLevel2-v0`` (unreleased, so the id stays): five obstacles (was four) and a base keep-out
      of 2.0 (was 3.0), ``reward_threshold`` 12.0 (was 15.0): the baseline's success falls to about 60 % (was
      73–78 %) while the planner oracle still certifies about 98 % of the instances solvable.
    * v0: ``obstacle_side_features`` (off by default, so the observation is unchanged unless it is asked for); the
      ``random`` scenario's resets are compiled, with the same draws from each sub-env's ``np_random``.
    * v0: ``info`` holds NumPy numbers only (``scenario`` an integer code, names in ``metadata["scenarios"]``;
      it was the name), every step also reports ``scenario`` and ``infeasible_draws``; an unknown argument is
      Python's ``TypeError`` wording; ``crowded`` resets compiled with the same draws. Dynamics, rewards,
      observations and episodes unchanged (bit-identical).
    * v0: the ``end_effector`` action mode (``max_ee_speed``), and the goal-conditioned
      ids for HER ``RedundantAvoidGoal-v0``, ``RedundantAvoidGoalLevel1-v0``, ``RedundantAvoidGoalLevel2-v0``
      (:mod:`~redundant_avoid_env.goal_env`: ``Dict`` observations, ``compute_reward``). New options only: the
      registered ids' dynamics, rewards and observations are unchanged.
    * v0: ``end_effector`` mode with ``link_features``: the look-ahead column is the clearance one step ahead under
      the agent's own last (resolved, normalized) joint command, no longer under the controller's, so that nothing
      of the controller is observed. Every other mode (and every registered id, whose ``link_features`` is off)
      is unchanged (bit-identical).
    * v0: the ``end_effector_null_space`` action mode (posture control through the null-space projector). A new
      option only: every other mode and every registered id is unchanged (bit-identical).
    * v0: ``proximity_margin``, the ``proximity`` term's margin, an argument (it was the constant 0.2, still the
      default): every registered id is unchanged (bit-identical).
    * v0: ``RedundantAvoidGoalLevel3-v0``, level 3's goal-conditioned twin (level 3 came after the goal ids). A new
      id only: every other id is unchanged.
    * v0: ``RedundantAvoidPenalized-v0`` (new), level 0 under the direct learners' training reward
      (``collision_penalty=30.0``, ``proximity_penalty=1.0``, ``terminate_on_collision=True``; ``reward_threshold``
      18.0), registered so that training by id reproduces it. A new id only: every other id is unchanged.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20, "scenarios": scenario_codes()}

    def __init__(self, render_mode: str | None = None, config: EnvConfig | None = None, **settings: Any) -> None:
        """``settings``: the arguments above (the fields of :class:`~redundant_avoid_env.config.EnvConfig`), or
        ``config``: an ``EnvConfig`` made beforehand."""
        self.config = build_config(config, settings)
        # EzPickle keeps the constructor's keyword arguments (the config's fields); pickle and deepcopy carry the
        # whole state on top (__getstate__ below), so that a copy continues the episode.
        utils.EzPickle.__init__(self, render_mode=render_mode, **self.config.to_kwargs())
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "scenarios": scenario_codes()}  # (with any registered since)
        self.task = self.config.make_task(1)
        self.observation_layout = self.config.observation_layout
        self.action_space, self.observation_space = self.config.spaces()
        self._renderer: Any = None
        self._trail: deque[NDArray[np.float64]] = deque(maxlen=TRAIL_POINTS)  # bounded: render time stays flat
        self._has_reset = False
        self._episode = _episode_arrays(0, 0)

    @property
    def settings(self) -> EnvConfig:
        """The former name of :attr:`config`."""
        return self.config

    # ------------------------------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        try:  # everything checked before anything changes (seed, RNG, episode)
            validation.check_seed(seed)
            scenario, pins = check_options(self.config, options)
        except ValueError:
            # Rejected: RNG and episode are as they were, but the wrappers gym.make adds have already acted on this
            # call (TimeLimit restarted its count): stepping on would break the time limit, so a reset is needed.
            self._has_reset = False
            raise
        super().reset(seed=seed)
        instance, rejected = draw_checked(self.config, self.np_random, scenario, pins)
        self.task.load(slice(None), [instance])
        self._has_reset = True
        self._trail = deque([self.task.positions[0, -1].copy()], maxlen=TRAIL_POINTS)
        if self.render_mode == "human":
            self.render()
        self._episode = _episode_arrays(scenario_code(instance.name), rejected)
        info = single_info(reset_info(self._episode, self.task.goal_distance, self.task.min_clearance), 0)
        return self.task.observe()[0], info

    def step(self, action: Any) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        if not self._has_reset:
            raise gym.error.ResetNeeded("Call reset() before step() (also needed after a rejected reset).")
        action_array = validate_action(action, self.action_space.shape)
        reward, terminated, step_info = self.task.step(action_array[None])
        if self.render_mode is not None:
            self._trail.append(self.task.positions[0, -1].copy())
        if self.render_mode == "human":
            self.render()
        # NumPy numbers, arrays copied (the info dict owns its values); the reset info's keys again.
        info = single_info(PackedInfo.of(step_info).then(EPISODE_INFO, (self._episode,)), 0)
        return self.task.observe()[0], float(reward[0]), bool(terminated[0]), False, info

    # ------------------------------------------------------------------------------------------------------
    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'You can specify the render_mode at initialization, e.g. gym.make("RedundantAvoid-v0", '
                'render_mode="rgb_array")'
            )
            return None
        if not self._has_reset:
            raise gym.error.ResetNeeded("Call reset() before render().")
        from .rendering import ArmRenderer

        if self._renderer is None:
            self._renderer = ArmRenderer(self.render_mode, render_fps=self.metadata["render_fps"])
        return self._renderer.render(scene_frame(self.task, 0, np.array(self._trail)))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # Copies (deepcopy, pickle) continue the episode: the whole state travels, RNG included, not just the
    # constructor arguments EzPickle keeps (config.to_kwargs(), still in _ezpickle_kwargs); a window or renderer
    # does not (a copy opens its own).
    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_renderer": None}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)


def _episode_arrays(code: int, rejected: int) -> NDArray[np.int64]:
    """The episode's entries of every info (batch of one, :data:`~.info.EPISODE_INFO`): its scenario code and the
    draws rejected before it."""
    return episode_block(np.array([code]), np.array([rejected]))


def _with_reward_table(doc: str) -> str:
    """The docstring with the reward table's formula, argument names and argument rows filled in."""
    names = ", ".join(f"``{row.argument}``" for row in REWARD_TABLE)
    return (doc.replace("    <reward arguments>", reward_argument_rows()).replace("<reward formula>", reward_formula())
            .replace("``<reward argument names>``", names))


RedundantAvoidEnv.__doc__ = _with_reward_table(RedundantAvoidEnv.__doc__ or "")


def validate_action(action: Any, shape: tuple[int, ...] | None) -> NDArray[np.float64]:
    """The action as float64 of ``shape``, or a ``ValueError`` (nothing in the episode has changed yet)."""
    return validation.check_action(action, shape)  # real numbers only; names the bad rows of a batch


def scene_frame(task: BatchedTask, row: int, trail: NDArray[np.float64]) -> Any:
    """What the renderer draws for episode ``row`` of ``task``."""
    from .rendering import SceneFrame

    control = task.control
    assert control is not None
    near = control.critical_obstacle[row] >= 0
    return SceneFrame(
        joint_positions=task.positions[row].copy(),
        goal=task.goal[row].copy(),
        goal_tolerance=task.goal_tolerance,
        obstacle_centers=task.centers[row].copy(),
        obstacle_radii=task.radii[row].copy(),
        obstacle_velocities=task.velocities[row].copy(),
        obstacle_active=task.active[row].copy(),
        influence_distance=task.controller.config.influence_distance,
        critical_point=control.critical_point[row].copy() if near else None,
        avoid_direction=control.avoid_direction[row].copy() if near else None,
        trail=trail.reshape(-1, 2),
        step=int(task.elapsed[row]),
        goal_distance=float(task.goal_distance[row]),
        min_clearance=float(task.min_clearance[row]),
        lam=float(control.lam[row]),
        collision=bool(task.min_clearance[row] < 0),
        world_half_width=min(task.workspace_half_width, task.arm.reach + 2.0),
    )
