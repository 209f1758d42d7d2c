"""``ObservationLayout``: the order, size and bounds of the observation's blocks, and readers that take them apart.

The observation itself is computed on the hot path (:func:`~redundant_avoid_env.kernels.observe_rows`); this
module is the one description of what is where (the blocks :data:`BLOCK_NAMES`, their content and bounds as in the
observation table of :class:`~redundant_avoid_env.env.RedundantAvoidEnv`), used by the spaces' bounds and by the
policies that read an observation (:mod:`agents.policies.baseline`, :mod:`agents.policies.look_ahead_filter`)::

    layout = ObservationLayout.of(env.unwrapped.config)
    q = layout.joint_angles(obs)              # (N, n) from atan2(sin, cos)
    centers = layout.obstacles(obs).centers   # (N, K, 2) world units, 0 where a slot is empty
    layout.slices["link_clearance"]           # slice(…) of the per-link clearances
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["BLOCK_NAMES", "OBSTACLE_FIELDS", "OBSTACLE_SLOT_SIZE", "ObservationLayout", "ObstacleSlots", "SIDE_FIELDS"]

#: The blocks in observation order (the last three only in residual mode / with ``link_features`` / with
#: ``obstacle_side_features``).
BLOCK_NAMES = ("cos_q", "sin_q", "end_effector", "goal", "goal_offset", "obstacles", "link_clearance",
               "controller_command", "link_features", "obstacle_sides")
#: Per-slot fields of the ``obstacle_sides`` block (after its first entry, the goal's bearing).
SIDE_FIELDS = ("bearing", "goal_line_offset", "arm_offset")
#: Bound of the side block's offsets (/R; an obstacle farther than 2 R only keeps its sign).
SIDE_OFFSET_BOUND = 2.0
#: Fields of one obstacle slot, as offsets into the slot.
OBSTACLE_FIELDS = {"offset": slice(0, 2), "velocity": slice(2, 4), "radius": 4, "present": 5}
OBSTACLE_SLOT_SIZE = 6
#: Clearances in the observation are clipped to this (world units): beyond it an obstacle is irrelevant.
CLEARANCE_CLIP = 5.0
#: Bound of obstacle positions relative to the end-effector, in units of the arm's reach.
RELATIVE_POSITION_BOUND = 4.0
#: Bound of obstacle velocity components (world units per step) in the observation.
VELOCITY_BOUND = 1.0


class _Arm(Protocol):
    @property
    def n_joints(self) -> int: ...
    @property
    def reach(self) -> float: ...


class LayoutSettings(Protocol):
    """The env settings the layout is read from (an :class:`~redundant_avoid_env.config.EnvConfig` is one; a
    protocol, so that this module, below the config, imports nothing of it)."""

    @property
    def arm(self) -> _Arm: ...
    @property
    def n_obstacles(self) -> int: ...
    @property
    def action_mode(self) -> str: ...
    @property
    def link_features(self) -> bool: ...
    @property
    def obstacle_side_features(self) -> bool: ...
    @property
    def max_radius(self) -> float: ...
    @property
    def max_joint_speed(self) -> float: ...


class ObstacleSlots(NamedTuple):
    """The obstacle slots of a batch of observations, in world units; empty slots are zeros."""

    centers: NDArray[np.float64]  # (N, K, 2)
    velocities: NDArray[np.float64]  # (N, K, 2) per step
    radii: NDArray[np.float64]  # (N, K)
    active: NDArray[np.bool_]  # (N, K)


@dataclass(frozen=True)
class ObservationLayout:
    """Where each block of the observation is, and its bounds.

    Args:
        n_joints: the arm's joints ``n``.
        n_obstacles: obstacle slots ``K``.
        residual: residual action mode (the controller's command is appended).
        link_features: the per-link features are appended.
        obstacle_side_features: the ``obstacle_sides`` block (which way round each obstacle) is appended.
        reach: the arm's reach ``R`` (positions are divided by it).
        max_radius: largest obstacle radius (bound of the radius and of negative clearances).
        max_joint_speed: rad per step of a unit command (scales the link features' gradient bound).
    """

    n_joints: int
    n_obstacles: int
    residual: bool = False
    link_features: bool = False
    reach: float = 12.0
    max_radius: float = 1.0
    max_joint_speed: float = 0.2
    obstacle_side_features: bool = False
    slices: dict[str, slice] = field(init=False, repr=False, compare=False)
    #: Entries of an observation (the end of the last block), fixed with the slices.
    size: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.n_joints < 1 or self.n_obstacles < 0:
            raise ValueError(f"n_joints must be >= 1 and n_obstacles >= 0, got {self.n_joints}, {self.n_obstacles}")
        slices: dict[str, slice] = {}
        start = 0
        for name, size in self._sizes():
            slices[name] = slice(start, start + size)
            start += size
        object.__setattr__(self, "slices", slices)
        # Every reader checks an observation's width against it: computed once, not per call.
        object.__setattr__(self, "size", start)

    @classmethod
    def of(cls, config: LayoutSettings) -> ObservationLayout:
        """The layout of the env built with ``config``."""
        return cls(n_joints=config.arm.n_joints, n_obstacles=config.n_obstacles,
                   residual=config.action_mode == "residual", link_features=config.link_features,
                   reach=config.arm.reach, max_radius=config.max_radius, max_joint_speed=config.max_joint_speed,
                   obstacle_side_features=config.obstacle_side_features)

    def _sizes(self) -> list[tuple[str, int]]:
        n, k = self.n_joints, self.n_obstacles
        sizes = [("cos_q", n), ("sin_q", n), ("end_effector", 2), ("goal", 2), ("goal_offset", 2),
                 ("obstacles", OBSTACLE_SLOT_SIZE * k), ("link_clearance", n)]
        if self.residual:
            sizes.append(("controller_command", n))
        if self.link_features:
            sizes.append(("link_features", n * (n + 2)))
        if self.obstacle_side_features:
            sizes.append(("obstacle_sides", 1 + len(SIDE_FIELDS) * k))
        return sizes

    # -- sizes and bounds ----------------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """The blocks present, in order."""
        return tuple(self.slices)

    @property
    def base_size(self) -> int:
        """Size without the link features and the obstacle sides."""
        for name in ("link_features", "obstacle_sides"):
            if name in self.slices:
                return self.slices[name].start
        return self.size

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Finite ``(low, high)`` of the observation, float64."""
        n, r_max = self.n_joints, self.max_radius
        low, high = np.empty(self.size), np.empty(self.size)
        parts: dict[str, tuple[Any, Any]] = {
            "cos_q": (-1.0, 1.0), "sin_q": (-1.0, 1.0), "end_effector": (-1.0, 1.0), "goal": (-1.0, 1.0),
            "goal_offset": (-2.0, 2.0), "link_clearance": (-r_max, CLEARANCE_CLIP), "controller_command": (-1.0, 1.0),
        }
        slot_low = np.array([-RELATIVE_POSITION_BOUND] * 2 + [-VELOCITY_BOUND] * 2 + [0.0, 0.0])
        slot_high = np.array([RELATIVE_POSITION_BOUND] * 2 + [VELOCITY_BOUND] * 2 + [r_max, 1.0])
        parts["obstacles"] = (np.tile(slot_low, self.n_obstacles), np.tile(slot_high, self.n_obstacles))
        # Per link: clearance gradient (n), clearance rate from the obstacle's motion, clearance one step ahead.
        gradient_bound = self.reach * self.max_joint_speed  # |∂d/∂c_j| <= distance to joint j (<= R) x joint speed
        link_low = np.concatenate((np.full(n, -gradient_bound), [-2.0 * VELOCITY_BOUND, -r_max - 1.0]))
        link_high = np.concatenate((np.full(n, gradient_bound), [2.0 * VELOCITY_BOUND, CLEARANCE_CLIP]))
        parts["link_features"] = (np.tile(link_low, n), np.tile(link_high, n))
        side_high = np.concatenate(([1.0], np.tile([1.0, SIDE_OFFSET_BOUND, SIDE_OFFSET_BOUND], self.n_obstacles)))
        parts["obstacle_sides"] = (-side_high, side_high)
        for name, where in self.slices.items():
            low[where], high[where] = parts[name]
        return low, high

    # -- build and read ------------------------------------------------------------------------------------
    def build(self, **blocks: ArrayLike) -> NDArray[np.float32]:
        """``(N, size)`` float32 observations from every block present (each ``(N, ...)`` with the block's size
        once flattened), clipped into the bounds in float64 and then cast, as the env does."""
        missing, unknown = set(self.names) - set(blocks), set(blocks) - set(self.names)
        if missing or unknown:
            raise ValueError(f"build needs exactly the blocks {self.names}; missing {sorted(missing)}, "
                             f"unknown {sorted(unknown)}")
        arrays = {name: np.asarray(value, dtype=np.float64) for name, value in blocks.items()}
        n_batch = arrays["cos_q"].shape[0] if arrays["cos_q"].ndim > 1 else 1
        out = np.empty((n_batch, self.size))
        for name, where in self.slices.items():
            out[:, where] = arrays[name].reshape(n_batch, where.stop - where.start)
        low, high = self.bounds()
        return np.clip(out, low, high).astype(np.float32)

    def block(self, observation: ArrayLike, name: str) -> NDArray[np.float64]:
        """The block ``name`` of ``observation`` (``(..., size)``), float64."""
        if name not in self.slices:
            raise ValueError(f"the observation has no block {name!r}; it has {self.names}")
        return self._array(observation)[..., self.slices[name]]

    def joint_angles(self, observation: ArrayLike) -> NDArray[np.float64]:
        """``(..., n)`` joint angles ``atan2(sin q, cos q)``."""
        obs = self._array(observation)
        return np.arctan2(obs[..., self.slices["sin_q"]], obs[..., self.slices["cos_q"]])

    def end_effector(self, observation: ArrayLike) -> NDArray[np.float64]:
        """``(..., 2)`` end-effector position, world units."""
        return self.block(observation, "end_effector") * self.reach

    def goal(self, observation: ArrayLike) -> NDArray[np.float64]:
        """``(..., 2)`` goal position, world units."""
        return self.block(observation, "goal") * self.reach

    def obstacles(self, observation: ArrayLike) -> ObstacleSlots:
        """The obstacle slots in world units (centres from their offsets to the end-effector)."""
        obs = self._array(observation)
        slots = obs[..., self.slices["obstacles"]].reshape(*obs.shape[:-1], self.n_obstacles, OBSTACLE_SLOT_SIZE)
        active = slots[..., OBSTACLE_FIELDS["present"]] > 0.5
        ee = self.end_effector(obs)
        offset = slots[..., OBSTACLE_FIELDS["offset"]]
        centers = np.where(active[..., None], offset * self.reach + ee[..., None, :], 0.0)
        velocities = np.where(active[..., None], slots[..., OBSTACLE_FIELDS["velocity"]], 0.0)
        radii = np.where(active, slots[..., OBSTACLE_FIELDS["radius"]], 0.0)
        return ObstacleSlots(centers, velocities, radii, active)

    def controller_command(self, observation: ArrayLike) -> NDArray[np.float64]:
        """``(..., n)`` the controller's normalized command (residual mode only)."""
        return self.block(observation, "controller_command")

    def link_feature_blocks(self, observation: ArrayLike) -> NDArray[np.float64]:
        """``(..., n, n + 2)`` per link: ``∂d/∂c`` (``n``), clearance rate, clearance one step ahead."""
        features = self.block(observation, "link_features")
        return features.reshape(*features.shape[:-1], self.n_joints, self.n_joints + 2)

    def obstacle_sides(self, observation: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(goal_bearing (...,), per_slot (..., K, 3))`` of the ``obstacle_sides`` block (fields
        :data:`SIDE_FIELDS`)."""
        block = self.block(observation, "obstacle_sides")
        return block[..., 0], block[..., 1:].reshape(*block.shape[:-1], self.n_obstacles, len(SIDE_FIELDS))

    def _array(self, observation: ArrayLike) -> NDArray[np.float64]:
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim < 1 or obs.shape[-1] != self.size:
            raise ValueError(f"observation must have {self.size} entries in its last axis ({self!r}), "
                             f"got shape {obs.shape}")
        return obs
