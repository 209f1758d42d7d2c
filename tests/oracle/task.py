"""Test oracle: the numpy twin of the batched task (the package steps it in numba: ``kernels.task_update``).

The numpy implementation the package had before the compiled kernels became its only one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from redundant_avoid_env.arm import (
    FloatArray,
    PlanarArm,
    joint_positions_batch,
    point_jacobian_from_positions,
)
from redundant_avoid_env.scenarios import Instance
from redundant_avoid_env.task import (  # noqa: F401  (the layout and settings are the package's)
    ACTION_MODES,
    CLEARANCE_CLIP,
    LOOK_AHEAD_GATE,
    PROXIMITY_MARGIN,
    RESIDUAL_GATES,
    RewardWeights,
    observation_bounds,
    observation_size,
)

from .controller import ControllerOutput, NullSpaceController, critical_points_every_link, smooth_lambda
from .geometry import segment_closest_points
from .obstacles import advance_obstacles, keepout_radii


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
        for row, instance in zip(index, instances, strict=True):
            k = instance.n_obstacles
            if k > self.n_obstacles:
                raise ValueError(f"instance has {k} obstacles but the env has n_obstacles={self.n_obstacles} slots")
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

    def load_arrays(self, rows: NDArray[np.int64], q0: FloatArray, goal: FloatArray, centers: FloatArray,
                    velocities: FloatArray, radii: FloatArray, counts: NDArray[np.int64]) -> None:
        """:meth:`load` from batched arrays (the package task's interface)."""
        self.load(np.asarray(rows), [Instance(q0[e], goal[e], centers[e, :c], velocities[e, :c], radii[e, :c])
                                     for e, c in enumerate(np.asarray(counts).tolist())])

    def _refresh(self) -> None:
        """Recompute what depends on the state: joint positions, clearances, goal distance, controller."""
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
    def step(self, action: FloatArray, reload: tuple | None = None
             ) -> tuple[FloatArray, NDArray[np.bool_], dict[str, np.ndarray]]:
        """Apply a validated ``(N, n)`` action: returns ``reward (N,)``, ``terminated (N,)`` and per-step arrays;
        ``reload`` (the package task's interface): then start those rows' new episodes (their step's values are
        the stepped ones here, which the vector env masks out)."""
        if reload is not None:
            out = self.step(action)
            self.load_arrays(*reload)
            return out
        assert self.control is not None
        if self.residual_gate != "none" and self.action_mode == "residual":
            # The residual acts only where the gate opens: exactly the controller elsewhere.
            action = np.clip(action, -1.0, 1.0) * self.residual_gate_weight()[:, None]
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


def task_link_features(task: Any) -> FloatArray:
    """``(N, n, n + 2)`` link features of the present state of a package ``BatchedTask`` (its observation block),
    computed here in numpy from the task's state and the controller's normalized command."""
    return link_geometry_features(
        task.positions, task.centers, task.velocities, np.where(task.active, task.radii, 0.0), task.active,
        task.arm.link_lengths, task.q, task.controller_command(), float(task.max_joint_speed),
    )
