"""The reaching-with-obstacles task, batched: state, one step of dynamics, reward, termination, observation.

:class:`BatchedTask` holds ``N`` independent episodes as arrays (batch dimension first). Both the single env
(``N = 1``) and the vector env step through it, so sub-env ``i`` of the vector env and a single env with the same
seed produce the same numbers. It knows nothing of rendering or of Gymnasium spaces' registration; it samples
nothing either (instances are handed to it), so all randomness stays with the envs' ``np_random``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import kernels
from .arm import FloatArray, PlanarArm
from .controller import ControllerOutput, NullSpaceController, _f64
from .info import InfoLayout, PackedInfo
from .observation import CLEARANCE_CLIP  # the observation's clip, defined with its layout
from .rewards import RewardWeights  # the task's reward weights (also imported from here)
from .scenarios import REPORT_COLLISION_DISTANCE, Instance

ACTION_MODES = ("joint_velocity", "residual", "end_effector", "end_effector_null_space")
#: The modes whose action is an end-effector velocity (plus, ``end_effector_null_space``, a null-space joint
#: velocity), resolved into a normalized joint command by :mod:`.end_effector`.
END_EFFECTOR_MODES = ("end_effector", "end_effector_null_space")
#: The task also steps ``"controller"``: the controller's raw command (no normalization, no speed clip), which
#: is what the evaluation protocols run.
TASK_ACTION_MODES = ACTION_MODES + ("controller",)
#: The compiled step's mode of each action mode: ``end_effector`` is resolved into a normalized joint command
#: first (:mod:`.end_effector`), which the kernel then applies as ``joint_velocity``.
KERNEL_ACTION_MODES = {"joint_velocity": 0.0, "residual": 1.0, "controller": 2.0, "end_effector": 0.0,
                       "end_effector_null_space": 0.0}
#: ``end_effector`` mode: the default end-effector speed of a unit action (world units per step), the analytic
#: controller's ``ee_speed``: an 8-unit start distance takes 16 steps, and a unit action still needs at most
#: ~0.2 rad per step on the stretched arm's base joint (reach 12 × 0.2 = 2.4 per step at full speed).
DEFAULT_MAX_EE_SPEED = 0.5
#: Collision rules: exact link-segment clearance below 0, or the report's (Table 1) joints and link midpoints
#: within ``REPORT_COLLISION_DISTANCE`` of an obstacle centre.
COLLISION_RULES = ("segments", "report_points")
#: Residual mode: ``"lambda"`` multiplies the action by the controller's priority weight λ ∈ [0, 1] of the state;
#: ``"look_ahead"`` by a weight that is 1 where the controller's own next step would bring a link within
#: ``LOOK_AHEAD_GATE[0]`` of an obstacle and 0 where it keeps every link beyond ``LOOK_AHEAD_GATE[1]``.
RESIDUAL_GATES = ("none", "lambda", "look_ahead")
#: Clearances (world units) of the ``look_ahead`` gate's half-cosine ramp: fully open at or below the first.
LOOK_AHEAD_GATE = (0.2, 0.6)
#: Default clearance (world units) below which the ``proximity`` reward term starts to penalize a link
#: (the env's ``proximity_margin``): half the controller's default safety distance, i.e. closer than the
#: controller itself lets a link come.
PROXIMITY_MARGIN = 0.2


#: The step's info (:meth:`BatchedTask.step`), in its key order: ``(key, block, row)`` over the blocks ``(bools,
#: floats, ints, previous ints, previous floats, joints)`` of the packs the kernel writes (the previous ones: the
#: state the step started from, whose controller output the step applied).
TASK_INFO = InfoLayout([
    ("is_success", 0, kernels.B_SUCCESS),
    ("goal_reached", 0, kernels.B_REACHED),
    ("is_collision", 0, kernels.B_COLLISION),
    ("cost", 1, kernels.F_COST),
    ("n_collisions", 2, kernels.I_N_COLLISIONS),
    ("collided", 0, kernels.B_COLLIDED),
    ("min_clearance", 1, kernels.F_MIN_CLEARANCE),
    ("episode_min_clearance", 1, kernels.F_EPISODE_MIN),
    ("goal_distance", 1, kernels.F_GOAL_DISTANCE),
    ("path_length", 1, kernels.F_PATH_LENGTH),
    ("critical_link", 3, kernels.I_CRITICAL_LINK),
    ("lambda", 4, kernels.F_LAMBDA),
    ("controller_action", 5, kernels.J_CONTROLLER_ACTION),
    *(("reward_" + name, 1, kernels.F_TERMS + term) for term, name in enumerate(kernels.REWARD_TERMS)),
])


def observation_size(n_joints: int, n_obstacles: int, action_mode: str, link_features: bool = False) -> int:
    """Length of the observation (:class:`~.observation.ObservationLayout` describes its blocks)."""
    from .observation import ObservationLayout

    return ObservationLayout(n_joints, n_obstacles, action_mode == "residual", link_features).size


def observation_bounds(n_joints: int, n_obstacles: int, action_mode: str, max_radius: float,
                       link_features: bool = False, reach: float = 12.0, max_joint_speed: float = 0.2,
                       obstacle_side_features: bool = False) -> tuple[FloatArray, FloatArray]:
    """Finite ``(low, high)`` of the observation: :meth:`~.observation.ObservationLayout.bounds`."""
    from .observation import ObservationLayout

    return ObservationLayout(n_joints, n_obstacles, action_mode == "residual", link_features, reach, max_radius,
                             max_joint_speed, obstacle_side_features).bounds()


def link_geometry_features(
    positions: FloatArray,
    centers: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    active: NDArray[np.bool_],
    link_lengths: FloatArray,
    q: FloatArray,
    command: FloatArray,
    max_joint_speed: float,
) -> FloatArray:
    """``(N, n, n + 2)``: for each link and its nearest active obstacle, what a residual needs to keep it clear.

    Per link ``i``: ``∂d_i/∂c`` (``n``), the change of its clearance per unit of normalized command on each joint
    (``max_joint_speed · n̂ᵀ J_p``, ``J_p`` the Jacobian of the link's closest point; exact to first order because
    the closest point slides along the link); the rate of change of its clearance from the obstacle's own motion
    (``−n̂ · v`` per step, ``n̂`` from the obstacle to the link, so < 0 when closing in); and the clearance one
    step ahead if ``command`` (the controller's; the env's ``end_effector`` mode passes the last applied one) is
    applied and the obstacle keeps its velocity (exact, not
    linearized: a fast swing is what it must reveal). Links whose clearance is ``>= CLEARANCE_CLIP`` (or with no
    obstacle) get zeros and ``CLEARANCE_CLIP``. (:func:`.kernels.link_features_row`, over a batch.)
    """
    n_batch, n_points, _ = positions.shape
    out = np.empty((n_batch, n_points - 1, n_points + 1))
    f64 = _f64
    kernels.link_features_batch(f64(q), f64(positions), f64(centers), f64(velocities), f64(radii),
                                np.array(active, dtype=np.bool_), f64(link_lengths), f64(command),
                                float(max_joint_speed), CLEARANCE_CLIP, out)
    return out


def wrap_angle(q: FloatArray) -> FloatArray:
    """Angles in ``[-π, π)``: the state stays bounded however long an episode runs."""
    return np.mod(q + np.pi, 2 * np.pi) - np.pi


_NO_ROWS = np.zeros(0, dtype=np.int64)
_NO_2D = np.zeros((0, 0))
_NO_3D = np.zeros((0, 0, 2))
_NO_STARTS = kernels.TaskStarts(_NO_ROWS, _NO_2D, _NO_2D, _NO_3D, _NO_3D, _NO_2D, _NO_ROWS)  # a step without starts


class BatchedTask:
    """``N`` episodes of the task stepped together, by one compiled kernel (:func:`.kernels.task_update`).

    Args:
        arm: the arm model.
        controller: the analytic controller (its command is the residual mode's base and is logged in ``info``).
        n_envs: batch size ``N``.
        n_obstacles: obstacle slots ``K``; an instance with fewer obstacles leaves the rest inactive.
        action_mode: ``"joint_velocity"``, ``"residual"`` or ``"controller"`` (the controller's raw command, the
            action ignored: the evaluation protocols).
        max_joint_speed: joint speed (rad per step) that a normalized command of 1 means.
        residual_scale: residual mode: normalized command ``= clip(controller / max_joint_speed + scale · a)``.
        goal_tolerance: the goal is reached when the end-effector is within this distance.
        terminate_on_collision: end the episode on the first collision.
        reward_weights: see :class:`RewardWeights`.
        workspace_half_width: obstacles bounce inside ``[-w, w]²``.
        base_keepout: per-slot keep-out radius around the base for moving obstacles is ``radius + base_keepout``
            (0 disables it).
        residual_gate: ``"lambda"``: in residual mode the action is first multiplied by the controller's ``λ``
            (0 away from obstacles), so the agent can only change the command near them; ``"look_ahead"``: by
            the gate of :meth:`look_ahead_clearance` (open only where the controller's next step comes close to
            an obstacle); ``"none"``: not gated.
        link_features: append :func:`link_geometry_features` (``n · (n + 2)`` values) to the observation; their
            look-ahead is under the controller's next command, in ``end_effector`` mode under
            :attr:`previous_command` (the agent's own last command: no controller output in that observation).
        obstacle_side_features: append which way round each obstacle (``1 + 3 K`` values,
            :func:`.kernels.obstacle_sides_row`; the ``obstacle_sides`` block of the observation layout).
        collision_rule: ``"segments"`` (exact clearance < 0) or ``"report_points"`` (the report's Table-1 rule;
            ``min_clearance`` is then over the report's checked points).
        wrap_angles: keep joint angles in ``[-π, π)`` (the envs); the evaluation protocols do not wrap.

    State: the arrays below are replaced, never written into, by :meth:`step` and :meth:`load`, so arrays handed
    out (``info``, observations) stay as they were.
    """

    def __init__(
        self,
        arm: PlanarArm,
        controller: NullSpaceController,
        n_envs: int,
        n_obstacles: int,
        action_mode: str,
        max_joint_speed: float,
        residual_scale: float,
        goal_tolerance: float,
        terminate_on_collision: bool,
        reward_weights: RewardWeights,
        workspace_half_width: float,
        base_keepout: float,
        max_radius: float,
        residual_gate: str = "none",
        link_features: bool = False,
        collision_rule: str = "segments",
        wrap_angles: bool = True,
        obstacle_side_features: bool = False,
        max_ee_speed: float = DEFAULT_MAX_EE_SPEED,
        proximity_margin: float = PROXIMITY_MARGIN,
    ) -> None:
        if residual_gate not in RESIDUAL_GATES:
            raise ValueError(f"residual_gate must be one of {RESIDUAL_GATES}, got {residual_gate!r}")
        if action_mode not in TASK_ACTION_MODES:
            raise ValueError(f"action_mode must be one of {TASK_ACTION_MODES}, got {action_mode!r}")
        if collision_rule not in COLLISION_RULES:
            raise ValueError(f"collision_rule must be one of {COLLISION_RULES}, got {collision_rule!r}")
        self.residual_gate = residual_gate
        self.link_features = bool(link_features)
        self.obstacle_side_features = bool(obstacle_side_features)
        self.arm = arm
        self.controller = controller
        self.n_envs = n_envs
        self.n_obstacles = n_obstacles
        self.action_mode = action_mode
        self.max_joint_speed = max_joint_speed
        self.residual_scale = residual_scale
        self.goal_tolerance = goal_tolerance
        self.terminate_on_collision = terminate_on_collision
        self.weights = reward_weights
        self.workspace_half_width = workspace_half_width
        self.base_keepout = base_keepout
        self.max_radius = max_radius
        self.collision_rule = collision_rule
        self.wrap_angles = bool(wrap_angles)
        self.max_ee_speed = float(max_ee_speed)
        self.proximity_margin = float(proximity_margin)
        obs_mode = "residual" if action_mode == "residual" else "joint_velocity"
        self.obs_low, self.obs_high = observation_bounds(arm.n_joints, n_obstacles, obs_mode, max_radius,
                                                         self.link_features, arm.reach, max_joint_speed,
                                                         self.obstacle_side_features)
        self._lengths = _f64(arm.link_lengths)
        t = np.zeros(kernels.N_TASK_PARAMS)
        t[kernels.T_ACTION_MODE] = KERNEL_ACTION_MODES[action_mode]
        t[kernels.T_MAX_JOINT_SPEED] = max_joint_speed
        t[kernels.T_RESIDUAL_SCALE] = residual_scale
        t[kernels.T_TOLERANCE] = goal_tolerance
        t[kernels.T_TERMINATE] = bool(terminate_on_collision)
        t[kernels.T_HALF_WIDTH] = workspace_half_width
        t[kernels.T_WRAP] = self.wrap_angles
        t[kernels.T_GATE] = RESIDUAL_GATES.index(residual_gate)
        t[kernels.T_GATE_LOW], t[kernels.T_GATE_HIGH] = LOOK_AHEAD_GATE
        t[kernels.T_COLLISION_RULE] = COLLISION_RULES.index(collision_rule)
        t[kernels.T_REPORT_DISTANCE] = REPORT_COLLISION_DISTANCE
        t[kernels.T_LINK_FEATURES] = self.link_features
        t[kernels.T_SIDE_FEATURES] = self.obstacle_side_features
        # end_effector mode: the look-ahead under the agent's own last command, so that no controller output
        # enters the observation ("nothing in the loop"); the other modes keep the controller's next command.
        t[kernels.T_LOOK_AHEAD_APPLIED] = action_mode in END_EFFECTOR_MODES
        t[kernels.T_CLEARANCE_CLIP] = CLEARANCE_CLIP
        t[kernels.T_REACH] = arm.reach
        t[kernels.T_PROXIMITY_MARGIN] = self.proximity_margin
        t[kernels.T_BASE_KEEPOUT] = base_keepout
        self._t = t
        self._w = reward_weights.as_array()
        self._config: object = None
        self._p = np.zeros(kernels.N_CONTROLLER_PARAMS)

        n, k = n_envs, n_obstacles
        self.goal = np.zeros((n, 2))
        self.radii = np.zeros((n, k))
        self.active = np.zeros((n, k), dtype=bool)
        self.keepout = np.zeros((n, k))
        self._packs = self._empty_packs()
        for pack in self._packs:
            pack[...] = 0
        self._floats[kernels.F_EPISODE_MIN] = np.inf
        self._loaded = False

    # -- the state, as views of the packs the kernel writes -------------------------------------------------
    def _empty_packs(self) -> kernels.TaskState:
        n, k, joints = self.n_envs, self.n_obstacles, self.arm.n_joints
        return kernels.TaskState(np.empty((n, joints + 1, 2)), np.empty((4, n, joints)),
                                 np.empty((kernels.N_FLOAT_ROWS, n)), np.empty((4, n), dtype=np.int64),
                                 np.empty((2, n, 2)), np.empty((n, joints, k)), np.empty((2, n, k, 2)),
                                 np.empty((5, n), dtype=np.bool_),
                                 np.empty((n, self.obs_low.shape[0]), dtype=np.float32))

    @property
    def _packs(self) -> kernels.TaskState:
        return kernels.TaskState(self.positions, self._joints, self._floats, self._ints, self._points, self._lclr,
                                 self._moved, self._bools, self._obs)

    @_packs.setter
    def _packs(self, packs: kernels.TaskState) -> None:
        (self.positions, self._joints, self._floats, self._ints, self._points, self._lclr, self._moved,
         self._bools, self._obs) = packs

    q = property(lambda self: self._joints[kernels.J_Q], doc="``(N, n)`` joint angles.")
    previous_command = property(lambda self: self._joints[kernels.J_COMMAND],
                                doc="``(N, n)`` the last step's normalized command (0 after a load).")
    centers = property(lambda self: self._moved[0], doc="``(N, K, 2)`` obstacle centres.")
    velocities = property(lambda self: self._moved[1], doc="``(N, K, 2)`` obstacle velocities per step.")
    goal_distance = property(lambda self: self._floats[kernels.F_GOAL_DISTANCE])
    episode_min_clearance = property(lambda self: self._floats[kernels.F_EPISODE_MIN])
    path_length = property(lambda self: self._floats[kernels.F_PATH_LENGTH])
    min_clearance = property(lambda self: self._floats[kernels.F_MIN_CLEARANCE],
                             doc="``(N,)`` the present clearance under the collision rule (``+inf``: none).")
    elapsed = property(lambda self: self._ints[kernels.I_ELAPSED])
    n_collisions = property(lambda self: self._ints[kernels.I_N_COLLISIONS])
    collided = property(lambda self: self._bools[kernels.B_COLLIDED])

    @property
    def control(self) -> ControllerOutput | None:
        """The controller's output for the present state (``None`` before the first :meth:`load`)."""
        if not self._loaded:
            return None
        return ControllerOutput(self._joints[kernels.J_JOINT_VELOCITY], self._floats[kernels.F_LAMBDA],
                                self._ints[kernels.I_CRITICAL_OBSTACLE], self._ints[kernels.I_CRITICAL_LINK],
                                self._points[0], self._points[1], self._lclr)

    @property
    def link_clearances(self) -> FloatArray:
        """``(N, n)`` each link's clearance to its nearest active obstacle (``+inf`` if none)."""
        if self.n_obstacles == 0:
            return np.full(self.q.shape, np.inf)
        return np.min(self._lclr, axis=2)

    def controller_command(self) -> FloatArray:
        """The controller's command for the present state, normalized to ``[-1, 1]``."""
        return np.clip(self._joints[kernels.J_JOINT_VELOCITY] / self.max_joint_speed, -1.0, 1.0)

    def _settings(self) -> kernels.TaskSettings:
        """The kernel's fixed arrays, the controller's settings those of its present config."""
        config = self.controller.config
        if config is not self._config:
            self._config, self._p = config, kernels.controller_params(config)
            self._fixed = kernels.TaskSettings(self._lengths, self._p, self._t, self._w, self.obs_low, self.obs_high)
        return self._fixed

    def _scene(self) -> kernels.TaskScene:
        return kernels.TaskScene(self.goal, self.radii, self.active, self.keepout)

    def kernel_state(self) -> tuple[kernels.TaskScene, kernels.TaskSettings, kernels.TaskState]:
        """The compiled pass's arrays for a rollout from the present state: the scene and the fixed settings (the
        task's own, to be read only) and a copy of the present state packs, to be stepped in place
        (:func:`redundant_avoid_env.route_geometry.route_rollouts`). The task itself is not changed."""
        return self._scene(), self._settings(), kernels.TaskState(*(np.array(a) for a in self._packs))

    # ------------------------------------------------------------------------------------------------------
    def load(self, rows: NDArray[np.int64] | slice, instances: list[Instance]) -> None:
        """Start new episodes in ``rows`` from ``instances`` (one per row)."""
        index = np.arange(self.n_envs)[rows]
        if len(index) != len(instances):
            raise ValueError(f"load got {len(instances)} instances for {len(index)} rows")
        n, k_slots = self.arm.n_joints, self.n_obstacles
        r = len(instances)
        q0 = np.zeros((r, n))
        goal = np.zeros((r, 2))
        centers = np.zeros((r, k_slots, 2))
        velocities = np.zeros((r, k_slots, 2))
        radii = np.zeros((r, k_slots))
        counts = np.zeros(r, dtype=np.int64)
        for e, instance in enumerate(instances):
            k = instance.n_obstacles
            if k > k_slots:
                raise ValueError(f"instance has {k} obstacles but the env has n_obstacles={k_slots} slots")
            q0[e] = instance.q0
            goal[e] = instance.goal
            centers[e, :k] = instance.centers
            velocities[e, :k] = instance.velocities
            radii[e, :k] = instance.radii
            counts[e] = k
        self.load_arrays(index, q0, goal, centers, velocities, radii, counts)

    def load_arrays(self, rows: NDArray[np.int64], q0: FloatArray, goal: FloatArray, centers: FloatArray,
                    velocities: FloatArray, radii: FloatArray, counts: NDArray[np.int64]) -> None:
        """:meth:`load` from batched arrays: ``q0 (R, n)``, ``goal (R, 2)``, ``centers/velocities (R, K, 2)``,
        ``radii (R, K)`` (``K`` the task's slots) and ``counts (R,)`` obstacles in use per row."""
        rows = np.array(rows, dtype=np.int64)
        # Copies, written in place by the kernel: arrays handed out before stay as they were.
        packs = kernels.TaskState(*(pack.copy() for pack in self._packs))
        self.goal, self.radii, self.active, self.keepout = (self.goal.copy(), self.radii.copy(), self.active.copy(),
                                                            self.keepout.copy())
        starts = kernels.TaskStarts(rows, _f64(q0), _f64(goal), _f64(centers), _f64(velocities), _f64(radii),
                                    np.array(counts, dtype=np.int64))
        kernels.task_update(True, starts, _NO_2D, self._scene(), self._settings(), packs, packs)
        self._packs = packs
        self._loaded = True

    # ------------------------------------------------------------------------------------------------------
    def step(self, action: FloatArray, reload: tuple[np.ndarray, ...] | None = None
             ) -> tuple[FloatArray, NDArray[np.bool_], PackedInfo]:
        """Apply a validated ``(N, n)`` action: returns ``reward (N,)``, ``terminated (N,)`` and the step's info
        arrays (a mapping of ``(N, ...)`` arrays, packed as :data:`TASK_INFO`).

        ``reload``: ``(rows, q0, goal, centers, velocities, radii, counts)`` as :meth:`load_arrays` takes them; those
        rows start their new episodes in this same pass instead of stepping (the vector env's ``NEXT_STEP``
        autoreset): their action is ignored and their reward, reward terms, cost and step flags are 0."""
        old = self._packs
        action = _f64(action)
        if self.action_mode in END_EFFECTOR_MODES:
            action = self._end_effector_command(action, old.positions)
        if action.shape != old.joints.shape[1:]:
            raise ValueError(f"action must have shape {old.joints.shape[1:]}, got {action.shape}")
        if reload is None:
            starts = _NO_STARTS
        else:
            rows, q0, goal, centers, velocities, radii, counts = reload
            rows, counts = np.array(rows, dtype=np.int64), np.array(counts, dtype=np.int64)
            q0, goal, centers, velocities, radii = _f64(q0), _f64(goal), _f64(centers), _f64(velocities), _f64(radii)
            # Copies, written in place by the kernel: arrays handed out before stay as they were.
            self.goal, self.radii, self.active, self.keepout = (self.goal.copy(), self.radii.copy(),
                                                                self.active.copy(), self.keepout.copy())
            starts = kernels.TaskStarts(rows, q0, goal, centers, velocities, radii, counts)
        packs = self._empty_packs()
        kernels.task_update(False, starts, action, self._scene(), self._settings(), old, packs)
        self._packs = packs
        # The info: rows of the packs the kernel wrote (TASK_INFO), batched per block by info.batch_info.
        info = PackedInfo(TASK_INFO, (packs.bools, packs.floats, packs.ints, old.ints, old.floats, packs.joints))
        return packs.floats[kernels.F_REWARD], packs.bools[kernels.B_TERMINATED], info

    def end_effector_command(self, action: FloatArray) -> FloatArray:
        """End-effector modes: the normalized ``(N, n)`` joint command that ``action`` resolves to now."""
        return self._end_effector_command(_f64(action), self.positions)

    def _end_effector_command(self, action: FloatArray, positions: FloatArray) -> FloatArray:
        """End-effector modes: the normalized joint command of the end-effector action at ``positions``."""
        from .end_effector import end_effector_action_dim, end_effector_command_batch

        shape = (self.n_envs, end_effector_action_dim(self.action_mode, self.arm.n_joints))
        if action.shape != shape:
            raise ValueError(f"action must have shape {shape} in {self.action_mode} mode, got {action.shape}")
        command = np.empty((self.n_envs, self.arm.n_joints))
        end_effector_command_batch(positions, np.ascontiguousarray(action), self.max_ee_speed, self.max_joint_speed,
                                   float(self.controller.config.damping), command)
        return command

    # ------------------------------------------------------------------------------------------------------
    def observe(self) -> NDArray[np.float32]:
        """``(N, obs_dim)`` float32 observation of the present state, clipped into its finite bounds (computed by
        the last step or load; a fresh array after each)."""
        return self._obs

    def look_ahead_clearance(self) -> FloatArray:
        """``(N,)`` smallest link clearance after one step of the controller's own command, obstacles moving on
        (bounces ignored); ``+inf`` without obstacles."""
        out = np.empty(self.n_envs)
        kernels.look_ahead_batch(self.q, self._joints[kernels.J_JOINT_VELOCITY], self.centers, self.velocities,
                                 self.radii, self.active, self._lengths, float(self.max_joint_speed), out)
        return out

    def residual_gate_weight(self) -> FloatArray:
        """``(N,)`` factor in [0, 1] of the residual action under ``residual_gate`` (1 for ``"none"``)."""
        if self.residual_gate == "lambda":
            return np.clip(self._floats[kernels.F_LAMBDA], 0.0, 1.0)
        if self.residual_gate == "look_ahead":
            low, high = LOOK_AHEAD_GATE
            x = np.clip((self.look_ahead_clearance() - low) / (high - low), 0.0, 1.0)
            return 0.5 * (1.0 + np.cos(np.pi * x))
        return np.ones(self.n_envs)
