"""The reaching-with-obstacles task, batched: state, one step of dynamics, reward, termination, observation.

:class:`BatchedTask` holds ``N`` independent episodes as arrays (batch dimension first). Both the single env
(``N = 1``) and the vector env step through it, so sub-env ``i`` of the vector env and a single env with the same
seed produce the same numbers. It knows nothing of rendering or of Gymnasium spaces' registration; it samples
nothing either (instances are handed to it), so all randomness stays with the envs' ``np_random``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import kernels
from .arm import FloatArray, PlanarArm, joint_positions_batch, point_jacobian_from_positions, segment_closest_points
from .controller import ControllerOutput, NullSpaceController, critical_points_every_link, smooth_lambda
from .obstacles import advance_obstacles, keepout_radii
from .scenarios import Instance

ACTION_MODES = ("joint_velocity", "residual")
#: Residual mode: ``"lambda"`` multiplies the action by the controller's priority weight λ ∈ [0, 1] of the state;
#: ``"look_ahead"`` by a weight that is 1 where the controller's own next step would bring a link within
#: ``LOOK_AHEAD_GATE[0]`` of an obstacle and 0 where it keeps every link beyond ``LOOK_AHEAD_GATE[1]``.
RESIDUAL_GATES = ("none", "lambda", "look_ahead")
#: Clearances (world units) of the ``look_ahead`` gate's half-cosine ramp: fully open at or below the first.
LOOK_AHEAD_GATE = (0.2, 0.6)
#: Clearances in the observation are clipped to this (world units): beyond it an obstacle is irrelevant.
CLEARANCE_CLIP = 5.0
#: Bound of obstacle positions relative to the end-effector, in units of the arm's reach.
RELATIVE_POSITION_BOUND = 4.0
#: Bound of obstacle velocity components (world units per step) in the observation.
VELOCITY_BOUND = 1.0
#: Clearance (world units) below which the ``proximity`` reward term starts to penalize a link: half the
#: controller's default safety distance, i.e. closer than the controller itself lets a link come.
PROXIMITY_MARGIN = 0.2


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (each reported in ``info`` as ``reward_<term>``).

    | term | per step | default |
    |---|---|---|
    | ``progress`` | ``w · (previous goal distance − goal distance)`` | 1.0 |
    | ``success`` | ``+w`` on the step the goal is reached | 10.0 |
    | ``collision`` | ``−w`` on every step the arm intersects an obstacle | 2.0 |
    | ``action`` | ``−w · mean(a²)`` of the (normalized) action | 0.01 |
    | ``smoothness`` | ``−w · mean((ċ_t − ċ_{t−1})²)`` of the normalized joint-velocity command | 0.05 |
    | ``proximity`` | ``−w · Σ_links max(0, 1 − clearance / PROXIMITY_MARGIN)`` (dense near-miss cost) | 0.0 |
    """

    progress: float = 1.0
    success: float = 10.0
    collision: float = 2.0
    action: float = 0.01
    smoothness: float = 0.05
    proximity: float = 0.0

    def __post_init__(self) -> None:
        for name in ("progress", "success", "collision", "action", "smoothness", "proximity"):
            check_weight(f"reward weight {name!r}", getattr(self, name))


def check_weight(label: str, value: object) -> None:
    """``ValueError`` naming ``label`` unless ``value`` is a finite number >= 0."""
    if not (isinstance(value, (int, float, np.floating, np.integer)) and np.isfinite(value) and value >= 0):
        raise ValueError(f"{label} must be a finite number >= 0, got {value!r}")


def observation_size(n_joints: int, n_obstacles: int, action_mode: str, link_features: bool = False) -> int:
    """Length of the observation (:class:`~.observation.ObservationLayout` describes its blocks)."""
    from .observation import ObservationLayout

    return ObservationLayout(n_joints, n_obstacles, action_mode == "residual", link_features).size


def observation_bounds(n_joints: int, n_obstacles: int, action_mode: str, max_radius: float,
                       link_features: bool = False, reach: float = 12.0, max_joint_speed: float = 0.2,
                       ) -> tuple[FloatArray, FloatArray]:
    """Finite ``(low, high)`` of the observation: :meth:`~.observation.ObservationLayout.bounds`."""
    from .observation import ObservationLayout

    return ObservationLayout(n_joints, n_obstacles, action_mode == "residual", link_features, reach, max_radius,
                             max_joint_speed).bounds()


def next_step_clearances(
    q: FloatArray,
    command: FloatArray,
    centers: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    active: NDArray[np.bool_],
    link_lengths: FloatArray,
    max_joint_speed: float,
) -> FloatArray:
    """``(N, n, K)`` link clearances after one step of ``command`` (normalized), every obstacle moved on by its
    velocity (bounces ignored); ``+inf`` for inactive obstacles."""
    next_positions = joint_positions_batch(q + max_joint_speed * command, link_lengths)
    _, distance = segment_closest_points(next_positions, centers + velocities)
    return np.where(active[:, None, :], distance - radii[:, None, :], np.inf)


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
    step ahead if ``command`` (the controller's) is applied and the obstacle keeps its velocity (exact, not
    linearized: a fast swing is what it must reveal). Links whose clearance is ``>= CLEARANCE_CLIP`` (or with no
    obstacle) get zeros and ``CLEARANCE_CLIP``.
    """
    n_batch, n_points, _ = positions.shape
    n = n_points - 1
    n_obstacles = centers.shape[1]
    features = np.zeros((n_batch, n, n + 2))
    features[..., -1] = CLEARANCE_CLIP
    if n_obstacles == 0:
        return features
    # Each link's closest point to each obstacle (task index link * K + obstacle), then its nearest obstacle.
    crit, link_clearances = critical_points_every_link(positions, centers, radii, active)
    nearest = np.argmin(link_clearances, axis=2)  # (N, n)
    task = np.arange(n)[None, :] * n_obstacles + nearest  # (N, n)
    clearance = np.take_along_axis(crit.clearance, task, axis=1)
    s = np.take_along_axis(crit.s, task, axis=1)
    normal = np.take_along_axis(crit.normal, task[..., None], axis=1)  # (N, n, 2)
    velocity = np.take_along_axis(velocities, nearest[..., None], axis=1)
    point_jacobian = point_jacobian_from_positions(
        np.repeat(positions, n, axis=0), np.tile(np.arange(n), n_batch), s.reshape(-1)
    ).reshape(n_batch, n, 2, n)
    gradient = np.einsum("bid,bidj->bij", normal, point_jacobian) * max_joint_speed
    drift = -np.sum(normal * velocity, axis=-1)
    ahead_all = next_step_clearances(q, command, centers, velocities, radii, active, link_lengths, max_joint_speed)
    ahead = np.take_along_axis(ahead_all, nearest[..., None], axis=2)[..., 0]
    near = clearance < CLEARANCE_CLIP
    features[..., :n] = np.where(near[..., None], gradient, 0.0)
    features[..., n] = np.where(near, drift, 0.0)
    features[..., n + 1] = np.where(near, np.minimum(ahead, CLEARANCE_CLIP), CLEARANCE_CLIP)
    return features


def proximity_cost(link_clearances: FloatArray) -> FloatArray:
    """``(N,)`` ``Σ_links max(0, 1 − clearance / PROXIMITY_MARGIN)``: 0 beyond the margin, 1 per link touching."""
    return np.sum(np.maximum(0.0, 1.0 - link_clearances / PROXIMITY_MARGIN), axis=-1)


def wrap_angle(q: FloatArray) -> FloatArray:
    """Angles in ``[-π, π)``: the state stays bounded however long an episode runs."""
    return np.mod(q + np.pi, 2 * np.pi) - np.pi


class BatchedTask:
    """``N`` episodes of the task stepped together.

    Args:
        arm: the arm model.
        controller: the analytic controller (its command is the residual mode's base and is logged in ``info``).
        n_envs: batch size ``N``.
        n_obstacles: obstacle slots ``K``; an instance with fewer obstacles leaves the rest inactive.
        action_mode: ``"joint_velocity"`` or ``"residual"``.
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
        link_features: append :func:`link_geometry_features` (``n · (n + 2)`` values) to the observation.

    Backend: ``step``, ``_refresh`` and ``observe`` run as compiled kernels (:mod:`.kernels`) when the backend is
    ``"numba"`` -- the process-wide switch (``REDUNDANT_AVOID_BACKEND=numpy|numba``, :func:`.kernels.set_backend`)
    unless the attribute :attr:`backend` pins one for this task. The numpy code below is the reference and the
    fallback (a controller that is not a plain :class:`NullSpaceController`, a configuration the kernels leave out).
    """

    #: ``"numpy"``, ``"numba"`` or ``None`` (follow :func:`.kernels.get_backend`).
    backend: str | None = None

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
    ) -> None:
        if residual_gate not in RESIDUAL_GATES:
            raise ValueError(f"residual_gate must be one of {RESIDUAL_GATES}, got {residual_gate!r}")
        self.residual_gate = residual_gate
        self.link_features = bool(link_features)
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
        self.obs_low, self.obs_high = observation_bounds(arm.n_joints, n_obstacles, action_mode, max_radius,
                                                         self.link_features, arm.reach, max_joint_speed)
        self._base_obs_size = base = observation_size(arm.n_joints, n_obstacles, action_mode)
        # The kernel fills the observation without the link features: its bounds, contiguous, made once.
        self._base_obs_low = np.ascontiguousarray(self.obs_low[:base])
        self._base_obs_high = np.ascontiguousarray(self.obs_high[:base])

        n, k = n_envs, n_obstacles
        self.q = np.zeros((n, arm.n_joints))
        self.goal = np.zeros((n, 2))
        self.centers = np.zeros((n, k, 2))
        self.velocities = np.zeros((n, k, 2))
        self.radii = np.zeros((n, k))
        self.active = np.zeros((n, k), dtype=bool)
        self.keepout = np.zeros((n, k))
        self.elapsed = np.zeros(n, dtype=np.int64)
        self.collided = np.zeros(n, dtype=bool)
        self.n_collisions = np.zeros(n, dtype=np.int64)
        self.episode_min_clearance = np.full(n, np.inf)
        self.path_length = np.zeros(n)
        self.previous_command = np.zeros((n, arm.n_joints))
        self.goal_distance = np.zeros(n)
        self.positions = np.zeros((n, arm.n_joints + 1, 2))
        self.control: ControllerOutput | None = None

    # ------------------------------------------------------------------------------------------------------
    def load(self, rows: NDArray[np.int64] | slice, instances: list[Instance]) -> None:
        """Start new episodes in ``rows`` from ``instances`` (one per row) and refresh the derived state."""
        index = np.arange(self.n_envs)[rows]
        use_kernels = self._use_kernels()
        for row, instance in zip(index, instances, strict=True):
            k = instance.n_obstacles
            if k > self.n_obstacles:
                raise ValueError(f"instance has {k} obstacles but the env has n_obstacles={self.n_obstacles} slots")
            if use_kernels and self._load_row_kernels(int(row), instance, k):
                continue
            self.q[row] = wrap_angle(instance.q0)
            self.goal[row] = instance.goal
            self.centers[row] = 0.0
            self.velocities[row] = 0.0
            self.radii[row] = 0.0
            self.active[row] = False
            self.centers[row, :k] = instance.centers
            self.velocities[row, :k] = instance.velocities
            self.radii[row, :k] = instance.radii
            self.active[row, :k] = True
            keepout = keepout_radii(self.centers[row], self.radii[row], self.base_keepout)
            self.keepout[row] = np.where(self.active[row], keepout, 0.0)
        if use_kernels:
            self._refresh_kernels()
            assert self.control is not None
            kernels.load_finish(np.ascontiguousarray(index, dtype=np.int64), self.elapsed, self.collided,
                                self.n_collisions, self.path_length, self.previous_command,
                                self.control.link_clearances, self.episode_min_clearance)
            return
        self.elapsed[index] = 0
        self.collided[index] = False
        self.n_collisions[index] = 0
        self.path_length[index] = 0.0
        self.previous_command[index] = 0.0
        self._refresh()
        clearance = self.min_clearance
        self.episode_min_clearance[index] = clearance[index]
        # A start in collision counts: the strict protocol never samples one, a pinned instance may.
        self.collided[index] = clearance[index] < 0
        self.n_collisions[index] = self.collided[index]

    def _refresh(self) -> None:
        """Recompute what depends on the state: joint positions, clearances, goal distance, controller."""
        if self._use_kernels():
            self._refresh_kernels()
            return
        self.positions = joint_positions_batch(self.q, self.arm.link_lengths)
        self.goal_distance = np.linalg.norm(self.positions[:, -1] - self.goal, axis=-1)
        self.control = self.controller.from_positions(
            self.positions, self.goal, self.centers, np.where(self.active, self.radii, 0.0), self.velocities,
            self.active,
        )

    @property
    def link_clearances(self) -> FloatArray:
        """``(N, n)`` each link's clearance to its nearest active obstacle (``+inf`` if none)."""
        assert self.control is not None
        if self.n_obstacles == 0:
            return np.full(self.q.shape, np.inf)
        return np.min(self.control.link_clearances, axis=2)

    @property
    def min_clearance(self) -> FloatArray:
        return np.min(self.link_clearances, axis=1)

    def controller_command(self) -> FloatArray:
        """The controller's command for the present state, normalized to ``[-1, 1]``."""
        assert self.control is not None
        return np.clip(self.control.joint_velocity / self.max_joint_speed, -1.0, 1.0)

    # ------------------------------------------------------------------------------------------------------
    def step(self, action: FloatArray) -> tuple[FloatArray, NDArray[np.bool_], dict[str, np.ndarray]]:
        """Apply a validated ``(N, n)`` action: returns ``reward (N,)``, ``terminated (N,)`` and per-step arrays."""
        assert self.control is not None
        if self.residual_gate != "none" and self.action_mode == "residual":
            # The residual acts only where the gate opens: exactly the controller elsewhere.
            action = np.clip(action, -1.0, 1.0) * self.residual_gate_weight()[:, None]
        if self._use_kernels() and self._kernel_step_ok(action):
            reward, terminated, info = self._step_kernels(action)
        else:
            reward, terminated, info = self._step_numpy(action)
        # Not in the kernels: a dense term on the new state's clearances, the same for both backends.
        proximity = self.weights.proximity
        if proximity:
            info["reward_proximity"] = reward_proximity = -proximity * proximity_cost(self.link_clearances)
            reward = reward + reward_proximity
        else:
            info["reward_proximity"] = np.zeros(self.n_envs)
        return reward, terminated, info

    def _step_numpy(self, action: FloatArray) -> tuple[FloatArray, NDArray[np.bool_], dict[str, np.ndarray]]:
        action = np.clip(action, -1.0, 1.0)
        controller_command = self.controller_command()
        controller_lambda = self.control.lam
        critical_link = self.control.critical_link
        if self.action_mode == "residual":
            command = np.clip(controller_command + self.residual_scale * action, -1.0, 1.0)
        else:
            command = action
        previous_distance = self.goal_distance
        previous_ee = self.positions[:, -1]

        self.q = wrap_angle(self.q + self.max_joint_speed * command)
        self.centers, self.velocities = advance_obstacles(
            self.centers, self.velocities, np.where(self.active, self.radii, 0.0), self.workspace_half_width,
            self.keepout,
        )
        self._refresh()

        clearance = self.min_clearance
        is_collision = clearance < 0
        reached = self.goal_distance < self.goal_tolerance
        self.elapsed += 1
        self.n_collisions += is_collision
        self.collided |= is_collision
        self.episode_min_clearance = np.minimum(self.episode_min_clearance, clearance)
        self.path_length += np.linalg.norm(self.positions[:, -1] - previous_ee, axis=-1)

        w = self.weights
        reward_progress = w.progress * (previous_distance - self.goal_distance)
        reward_success = w.success * reached
        reward_collision = -w.collision * is_collision
        reward_action = -w.action * np.mean(action * action, axis=-1)
        change = command - self.previous_command
        reward_smoothness = np.where(self.elapsed > 1, -w.smoothness * np.mean(change * change, axis=-1), 0.0)
        self.previous_command = command
        reward = reward_progress + reward_success + reward_collision + reward_action + reward_smoothness

        terminated = reached | (self.terminate_on_collision & is_collision)
        info = {
            "is_success": reached & ~self.collided,
            "goal_reached": reached,
            "is_collision": is_collision,
            "cost": is_collision.astype(np.float64),
            "n_collisions": self.n_collisions.copy(),
            "collided": self.collided.copy(),
            "min_clearance": clearance,
            "episode_min_clearance": self.episode_min_clearance.copy(),
            "goal_distance": self.goal_distance.copy(),
            "path_length": self.path_length.copy(),
            "critical_link": critical_link,
            "lambda": controller_lambda,
            "controller_action": controller_command,
            "reward_progress": reward_progress,
            "reward_success": reward_success,
            "reward_collision": reward_collision,
            "reward_action": reward_action,
            "reward_smoothness": reward_smoothness,
        }
        return reward, terminated, info

    # ------------------------------------------------------------------------------------------------------
    def observe(self) -> NDArray[np.float32]:
        """``(N, obs_dim)`` float32 observation of the present state, clipped into its finite bounds."""
        base = self._base_obs_size
        if self.control is not None and self._use_kernels():
            out = np.empty((self.n_envs, base), dtype=np.float32)
            kernels.task_observe(
                self.q, self.positions, self.goal, self.centers, self.velocities, self.radii, self.active,
                self.control.link_clearances, self.control.joint_velocity, float(self.max_joint_speed),
                self._arm_reach(), self.action_mode == "residual", CLEARANCE_CLIP, self._base_obs_low,
                self._base_obs_high, out,
            )
            if not self.link_features:
                return out
            extra = self._link_features().reshape(self.n_envs, -1)
            extra = np.clip(extra, self.obs_low[base:], self.obs_high[base:]).astype(np.float32)
            return np.concatenate((out, extra), axis=1)
        reach = self.arm.reach
        ee = self.positions[:, -1]
        parts = [np.cos(self.q), np.sin(self.q), ee / reach, self.goal / reach, (self.goal - ee) / reach]
        if self.n_obstacles:
            relative = (self.centers - ee[:, None, :]) / reach
            mask = self.active[..., None]
            obstacle = np.concatenate(
                (
                    np.where(mask, relative, 0.0),
                    np.where(mask, self.velocities, 0.0),
                    np.where(self.active, self.radii, 0.0)[..., None],
                    self.active[..., None].astype(np.float64),
                ),
                axis=-1,
            )
            parts.append(obstacle.reshape(self.n_envs, -1))
        parts.append(np.minimum(self.link_clearances, CLEARANCE_CLIP))
        if self.action_mode == "residual":
            parts.append(self.controller_command())
        if self.link_features:
            parts.append(self._link_features().reshape(self.n_envs, -1))
        observation = np.concatenate(parts, axis=-1)
        return np.clip(observation, self.obs_low, self.obs_high).astype(np.float32)

    def look_ahead_clearance(self) -> FloatArray:
        """``(N,)`` smallest link clearance after one step of the controller's own command, obstacles moving on
        (bounces ignored); ``+inf`` without obstacles."""
        if self.n_obstacles == 0:
            return np.full(self.n_envs, np.inf)
        clearance = next_step_clearances(self.q, self.controller_command(), self.centers, self.velocities,
                                         self.radii, self.active, self.arm.link_lengths, float(self.max_joint_speed))
        return np.min(clearance, axis=(1, 2))

    def residual_gate_weight(self) -> FloatArray:
        """``(N,)`` factor in [0, 1] of the residual action under ``residual_gate`` (1 for ``"none"``)."""
        assert self.control is not None
        if self.residual_gate == "lambda":
            return np.clip(self.control.lam, 0.0, 1.0)
        if self.residual_gate == "look_ahead":
            return smooth_lambda(self.look_ahead_clearance(), *LOOK_AHEAD_GATE)
        return np.ones(self.n_envs)

    def _link_features(self) -> FloatArray:
        return link_geometry_features(
            self.positions, self.centers, self.velocities, np.where(self.active, self.radii, 0.0), self.active,
            self.arm.link_lengths, self.q, self.controller_command(), float(self.max_joint_speed),
        )

    # ------------------------------------------------------------------------------------------------------
    # The numba backend: the same numbers as the numpy code above, one compiled pass over the batch.
    # ------------------------------------------------------------------------------------------------------
    _kernel_key: tuple | None = None
    _kernel_supported = False
    _kernel_params: FloatArray | None = None

    def _use_kernels(self) -> bool:
        backend = self.backend if self.backend is not None else kernels.get_backend()
        if backend != "numba" or not kernels.HAVE_NUMBA or type(self.controller) is not NullSpaceController:
            return False
        config = self.controller.config
        if self._kernel_key is None or self._kernel_key[0] is not config or self._kernel_key[1] != self.n_obstacles:
            self._kernel_key = (config, self.n_obstacles)
            self._kernel_supported = kernels.supports(config, self.n_obstacles)
            self._kernel_params = kernels.controller_params(config) if self._kernel_supported else None
        return self._kernel_supported

    def _refresh_kernels(self) -> None:
        n_envs, n = self.q.shape
        positions = np.empty((n_envs, n + 1, 2))
        joint_velocity = np.empty((n_envs, n))
        fctl = np.empty((2, n_envs))
        ictl = np.empty((2, n_envs), dtype=np.int64)
        pctl = np.empty((2, n_envs, 2))
        link_clearances = np.empty((n_envs, n, self.n_obstacles))
        kernels.task_refresh(self.q, self.goal, self.centers, self.radii, self.velocities, self.active,
                             self.arm.link_lengths, self._kernel_params, positions, joint_velocity, fctl, ictl, pctl,
                             link_clearances)
        self.positions = positions
        self.goal_distance, lam = fctl
        critical_obstacle, critical_link = ictl
        critical_point, avoid_direction = pctl
        self.control = ControllerOutput(joint_velocity, lam, critical_obstacle, critical_link, critical_point,
                                        avoid_direction, link_clearances)

    _reach_of: tuple | None = None

    def _arm_reach(self) -> float:
        """``arm.reach`` (a sum over the links) cached per arm and link-length array."""
        arm = self.arm
        if self._reach_of is None or self._reach_of[0] is not arm or self._reach_of[1] is not arm.link_lengths:
            self._reach_of = (arm, arm.link_lengths, float(arm.reach))
        return self._reach_of[2]

    def _load_row_kernels(self, row: int, instance: Instance, k: int) -> bool:
        """``load``'s per-row writes by a kernel; ``False`` (nothing written) where numpy's broadcasting rules must
        decide: arrays not of the exact shapes ``q0 (n,)``, ``goal (2,)``, ``centers/velocities (k, 2)``,
        ``radii (k,)``."""
        f64 = kernels._f64
        q0, goal, centers = f64(instance.q0), f64(instance.goal), f64(instance.centers)
        velocities, radii = f64(instance.velocities), f64(instance.radii)
        if (q0.shape != self.q.shape[1:] or goal.shape != (2,) or centers.shape != (k, 2)
                or velocities.shape != (k, 2) or radii.shape != (k,)):
            return False
        kernels.load_row(row, q0, goal, centers, velocities, radii, self.q, self.goal, self.centers, self.velocities,
                         self.radii, self.active, self.keepout, float(self.base_keepout))
        return True

    _task_key: tuple | None = None
    _task_array: FloatArray | None = None

    def _task_params(self) -> FloatArray:
        w = self.weights
        key = (self.action_mode, self.max_joint_speed, self.residual_scale, self.goal_tolerance,
               self.terminate_on_collision, w.progress, w.success, w.collision, w.action, w.smoothness,
               self.workspace_half_width)
        if key != self._task_key:
            self._task_key = key
            self._task_array = np.array((key[0] == "residual",) + key[1:], dtype=np.float64)
        return self._task_array  # type: ignore[return-value]

    def _kernel_step_ok(self, action: FloatArray) -> bool:
        return isinstance(action, np.ndarray) and action.shape == self.q.shape

    def _step_kernels(self, action: FloatArray) -> tuple[FloatArray, NDArray[np.bool_], dict[str, np.ndarray]]:
        control = self.control
        assert control is not None
        n_envs, n = self.q.shape
        k = self.n_obstacles
        positions = np.empty((n_envs, n + 1, 2))
        nst = np.empty((4, n_envs, n))
        fst = np.empty((14, n_envs))
        ist = np.empty((3, n_envs), dtype=np.int64)
        pst = np.empty((2, n_envs, 2))
        link_clearances = np.empty((n_envs, n, k))
        cv = np.empty((2, n_envs, k, 2))
        bst = np.empty((5, n_envs), dtype=np.bool_)
        args = (np.ascontiguousarray(action, dtype=np.float64), self.q, self.goal, self.centers, self.velocities,
                self.radii, self.active, self.keepout, control.joint_velocity, self.positions, self.goal_distance,
                self.elapsed, self.n_collisions, self.collided, self.episode_min_clearance, self.path_length,
                self.previous_command, self.arm.link_lengths, self._kernel_params, self._task_params(),
                positions, nst, fst, ist, pst, link_clearances, cv, bst)
        if n_envs >= kernels.PARALLEL_THRESHOLD:
            kernels.task_step_parallel(*args, kernels.PARALLEL_CHUNK)
        else:
            kernels.task_step(*args)
        self.positions = positions
        self.q, joint_velocity, command, controller_command = nst
        (self.goal_distance, lam, goal_distance, clearance, self.episode_min_clearance, episode_min_clearance,
         path_length, cost, reward_progress, reward_success, reward_collision, reward_action, reward_smoothness,
         reward) = fst
        critical_obstacle, critical_link, n_collisions = ist
        critical_point, avoid_direction = pst
        self.centers, self.velocities = cv
        is_collision, reached, terminated, is_success, collided = bst
        self.control = ControllerOutput(joint_velocity, lam, critical_obstacle, critical_link, critical_point,
                                        avoid_direction, link_clearances)
        self.previous_command = command
        info = {
            "is_success": is_success,
            "goal_reached": reached,
            "is_collision": is_collision,
            "cost": cost,
            "n_collisions": n_collisions,
            "collided": collided,
            "min_clearance": clearance,
            "episode_min_clearance": episode_min_clearance,
            "goal_distance": goal_distance,
            "path_length": path_length,
            "critical_link": control.critical_link,
            "lambda": control.lam,
            "controller_action": controller_command,
            "reward_progress": reward_progress,
            "reward_success": reward_success,
            "reward_collision": reward_collision,
            "reward_action": reward_action,
            "reward_smoothness": reward_smoothness,
        }
        return reward, terminated, info
