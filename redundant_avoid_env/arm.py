"""Kinematics of a planar serial arm with revolute joints.

Two implementations of the same quantities live here:

* :class:`PlanarArm` builds every pose by composing :class:`gtsam.Pose2` transforms, as the project report
  did. It is the *reference*: slow but obviously right.
* the module-level ``*_batch`` functions work over a leading batch dimension: numpy kinematics, and the link
  clearances of the compiled geometry (:func:`.kernels.link_obstacle_gap`, where an obstacle's shape is known).
  Tests assert they agree with the GTSAM reference to 1e-9 and with finite differences.

Conventions: the base sits at the origin and the zero configuration points along +y (base frame
``Pose2(0, 0, 90°)``). ``q[i]`` is the angle of joint ``i`` relative to link ``i - 1``. Link ``k`` runs from
joint position ``k`` to joint position ``k + 1``; position ``n`` is the end-effector.
"""

from __future__ import annotations

from collections.abc import Sequence

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .kernels import link_gaps_batch

BASE_ANGLE = np.pi / 2

FloatArray = NDArray[np.float64]


def _perp(v: FloatArray) -> FloatArray:
    """Rotate 2-D vectors (last axis) by +90°: the velocity of a point at ``v`` from a unit-rate joint."""
    return np.stack((-v[..., 1], v[..., 0]), axis=-1)


def validate_link_lengths(link_lengths: ArrayLike) -> FloatArray:
    lengths = np.asarray(link_lengths, dtype=np.float64)
    if lengths.ndim != 1 or lengths.size < 2:
        raise ValueError(f"link_lengths must be a 1-D sequence of at least 2 lengths, got shape {lengths.shape}")
    if not np.all(np.isfinite(lengths)) or np.any(lengths <= 0):
        raise ValueError(f"link_lengths must all be finite and > 0, got {lengths.tolist()}")
    return lengths


# ----------------------------------------------------------------------------------------------------------
# Batched numpy kernels (batch dimension first)
# ----------------------------------------------------------------------------------------------------------


def link_angles_batch(q: FloatArray) -> FloatArray:
    """Absolute angle of every link, ``(N, n)``."""
    return BASE_ANGLE + np.cumsum(q, axis=-1)


def joint_positions_batch(q: FloatArray, link_lengths: FloatArray) -> FloatArray:
    """Positions of base, joints and end-effector, ``(N, n + 1, 2)``; base first."""
    angles = link_angles_batch(q)
    steps = np.stack((np.cos(angles), np.sin(angles)), axis=-1) * link_lengths[:, None]
    positions = np.zeros(q.shape[:-1] + (q.shape[-1] + 1, 2))
    np.cumsum(steps, axis=-2, out=positions[..., 1:, :])
    return positions


def point_jacobian_from_positions(joint_positions: FloatArray, link: NDArray[np.int_], s: FloatArray) -> FloatArray:
    """Position Jacobian ``(N, 2, n)`` of the point at fraction ``s`` along link ``link`` (one per batch row).

    Joint ``j`` moves the point at ``perp(p - p_j)`` per unit rate if ``j <= link``, not at all otherwise.
    """
    n_batch, n_points, _ = joint_positions.shape
    n_joints = n_points - 1
    rows = np.arange(n_batch)
    start = joint_positions[rows, link]
    point = start + s[:, None] * (joint_positions[rows, link + 1] - start)
    columns = _perp(point[:, None, :] - joint_positions[:, :n_joints, :])  # (N, n, 2)
    columns *= (np.arange(n_joints)[None, :] <= link[:, None])[..., None]
    return np.swapaxes(columns, 1, 2)


def end_effector_jacobian_from_positions(joint_positions: FloatArray) -> FloatArray:
    """End-effector position Jacobian ``(N, 2, n)``."""
    columns = _perp(joint_positions[:, -1:, :] - joint_positions[:, :-1, :])
    return np.swapaxes(columns, 1, 2)


def segment_closest_points(
    joint_positions: FloatArray, centers: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Closest point of every link segment to every centre.

    Args:
        joint_positions: ``(N, n + 1, 2)``.
        centers: ``(N, K, 2)``.

    Returns:
        ``s`` — fraction along each link of its closest point, ``(N, n, K)`` in ``[0, 1]``;
        ``distance`` — centre-to-segment distance, ``(N, n, K)``.
    """
    positions = np.ascontiguousarray(joint_positions, dtype=np.float64)
    centers = np.ascontiguousarray(centers, dtype=np.float64)
    shape = (positions.shape[0], positions.shape[1] - 1, centers.shape[1])
    s, distance = np.empty(shape), np.empty(shape)
    link_gaps_batch(positions, centers, np.zeros(centers.shape[:2]), s, distance)  # radius 0: to the centre
    return s, distance


def clearances_batch(joint_positions: FloatArray, centers: FloatArray, radii: FloatArray) -> FloatArray:
    """Signed distance ``(N, n, K)`` from each link segment to each circle; ``< 0`` is a collision
    (:func:`.kernels.link_obstacle_gap` of each pair)."""
    positions = np.ascontiguousarray(joint_positions, dtype=np.float64)
    centers = np.ascontiguousarray(centers, dtype=np.float64)
    radii = np.ascontiguousarray(np.broadcast_to(radii, centers.shape[:2]), dtype=np.float64)
    shape = (positions.shape[0], positions.shape[1] - 1, centers.shape[1])
    s, gaps = np.empty(shape), np.empty(shape)
    link_gaps_batch(positions, centers, radii, s, gaps)
    return gaps


# ----------------------------------------------------------------------------------------------------------
# The GTSAM reference model
# ----------------------------------------------------------------------------------------------------------


class PlanarArm:
    """A planar serial arm of revolute joints, base at the origin, zero configuration along +y.

    Args:
        link_lengths: length of each link, all finite and ``> 0``; default six links of 2.0.

    The single-configuration methods compose :class:`gtsam.Pose2` transforms (the reference); the
    ``*_batch`` methods call the numpy kernels of this module.
    """

    def __init__(self, link_lengths: Sequence[float] | ArrayLike = (2.0,) * 6) -> None:
        self.link_lengths = validate_link_lengths(link_lengths)
        self.link_lengths.setflags(write=False)
        self.base = gtsam.Pose2(0.0, 0.0, BASE_ANGLE)

    @property
    def n_joints(self) -> int:
        return int(self.link_lengths.size)

    @property
    def n_links(self) -> int:
        return int(self.link_lengths.size)

    @property
    def reach(self) -> float:
        """Largest distance of the end-effector from the base."""
        return float(self.link_lengths.sum())

    @property
    def inner_reach(self) -> float:
        """Smallest distance of the end-effector from the base (0 unless one link outgrows the rest)."""
        longest = float(self.link_lengths.max())
        return max(0.0, 2 * longest - self.reach)

    def __repr__(self) -> str:
        return f"PlanarArm(link_lengths={tuple(self.link_lengths.tolist())})"

    # -- validation ------------------------------------------------------------------------------------
    def validate_q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        """``q`` as a float array of shape ``(n,)``, or a ``ValueError`` naming ``name``."""
        array = np.asarray(q, dtype=np.float64)
        if array.shape != (self.n_joints,):
            raise ValueError(f"{name} must have shape ({self.n_joints},), got {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} must be finite, got {array.tolist()}")
        return array

    def validate_q_batch(self, q: ArrayLike, name: str = "q") -> FloatArray:
        array = np.asarray(q, dtype=np.float64)
        if array.ndim != 2 or array.shape[1] != self.n_joints:
            raise ValueError(f"{name} must have shape (N, {self.n_joints}), got {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} must be finite")
        return array

    # -- GTSAM reference -------------------------------------------------------------------------------
    def joint_poses(self, q: ArrayLike) -> list[gtsam.Pose2]:
        """Frame of each joint (after its rotation) and, last, the end-effector frame: ``n + 1`` poses."""
        q = self.validate_q(q)
        poses = []
        pose = self.base
        for i in range(self.n_joints):
            pose = pose.compose(gtsam.Pose2(0.0, 0.0, float(q[i])))
            poses.append(pose)
            pose = pose.compose(gtsam.Pose2(float(self.link_lengths[i]), 0.0, 0.0))
        poses.append(pose)
        return poses

    def fk(self, q: ArrayLike) -> gtsam.Pose2:
        """End-effector pose, composed from ``gtsam.Pose2`` transforms."""
        return self.joint_poses(q)[-1]

    def joint_positions(self, q: ArrayLike) -> FloatArray:
        """Base, joint and end-effector positions, ``(n + 1, 2)``; base first."""
        return np.array([[pose.x(), pose.y()] for pose in self.joint_poses(q)])

    def jacobian(self, q: ArrayLike, orientation: bool = False) -> FloatArray:
        """End-effector Jacobian: ``(2, n)`` for position, ``(3, n)`` with the orientation row."""
        return self.point_jacobian(q, self.n_links - 1, 1.0, orientation=orientation)

    def point_jacobian(self, q: ArrayLike, link: int, s: float, orientation: bool = False) -> FloatArray:
        """Jacobian ``(2, n)`` (or ``(3, n)``) of the point at fraction ``s ∈ [0, 1]`` along link ``link``."""
        if isinstance(link, (bool, np.bool_)) or not (isinstance(link, (int, np.integer)) and 0 <= link < self.n_links):
            raise ValueError(f"link must be an integer in [0, {self.n_links - 1}], got {link!r}")
        if not (np.isfinite(s) and 0.0 <= s <= 1.0):
            raise ValueError(f"s must be in [0, 1], got {s!r}")
        poses = self.joint_poses(q)
        # The point lies on link `link`: in that joint's frame it is at (s * length, 0).
        point = poses[link].transformFrom(np.array([s * self.link_lengths[link], 0.0]))
        jac = np.zeros((3 if orientation else 2, self.n_joints))
        for j in range(link + 1):
            lever = point - poses[j].translation()
            jac[0, j] = -lever[1]
            jac[1, j] = lever[0]
            if orientation:
                jac[2, j] = 1.0
        return jac

    def clearances(self, q: ArrayLike, centers: ArrayLike, radii: ArrayLike) -> FloatArray:
        """Signed distance ``(n_links, n_obstacles)`` from each link segment to each circle; ``< 0`` collides."""
        centers_arr, radii_arr = validate_circles(centers, radii)
        positions = self.joint_positions(q)
        return clearances_batch(positions[None], centers_arr[None], radii_arr[None])[0]

    # -- batched numpy kernels -------------------------------------------------------------------------
    def joint_positions_batch(self, q: ArrayLike) -> FloatArray:
        """``(N, n + 1, 2)`` joint positions for a batch ``(N, n)`` of configurations."""
        return joint_positions_batch(self.validate_q_batch(q), self.link_lengths)

    def jacobian_batch(self, q: ArrayLike) -> FloatArray:
        """``(N, 2, n)`` end-effector position Jacobians."""
        return end_effector_jacobian_from_positions(self.joint_positions_batch(q))

    def point_jacobian_batch(self, q: ArrayLike, link: ArrayLike, s: ArrayLike) -> FloatArray:
        """``(N, 2, n)`` Jacobians of the point at fraction ``s`` along ``link`` (scalars or ``(N,)`` each)."""
        q = self.validate_q_batch(q)
        link_raw = np.asarray(link)
        if link_raw.dtype == bool or not np.issubdtype(link_raw.dtype, np.integer):
            raise ValueError(f"link must be integers in [0, {self.n_links - 1}], got dtype {link_raw.dtype}")
        if link_raw.ndim > 1 or (link_raw.ndim == 1 and link_raw.shape[0] != q.shape[0]):
            raise ValueError(f"link must be a scalar or have shape ({q.shape[0]},), got {link_raw.shape}")
        s_raw = np.asarray(s, dtype=np.float64)
        if s_raw.ndim > 1 or (s_raw.ndim == 1 and s_raw.shape[0] != q.shape[0]):
            raise ValueError(f"s must be a scalar or have shape ({q.shape[0]},), got {s_raw.shape}")
        link_arr = np.broadcast_to(link_raw.astype(np.int64), q.shape[:1])
        s_arr = np.broadcast_to(s_raw, q.shape[:1])
        if np.any((link_arr < 0) | (link_arr >= self.n_links)):
            raise ValueError(f"link must be in [0, {self.n_links - 1}]")
        if np.any(~np.isfinite(s_arr) | (s_arr < 0) | (s_arr > 1)):
            raise ValueError("s must be in [0, 1]")
        return point_jacobian_from_positions(joint_positions_batch(q, self.link_lengths), link_arr, s_arr)

    def clearances_batch(self, q: ArrayLike, centers: ArrayLike, radii: ArrayLike) -> FloatArray:
        """``(N, n_links, K)`` signed clearances for ``q (N, n)``, ``centers (N, K, 2)``, ``radii (N, K)``."""
        positions = self.joint_positions_batch(q)
        centers_arr = np.asarray(centers, dtype=np.float64)
        radii_arr = np.asarray(radii, dtype=np.float64)
        if centers_arr.ndim != 3 or centers_arr.shape[0] != positions.shape[0] or centers_arr.shape[2] != 2:
            raise ValueError(f"centers must have shape (N, K, 2) with N={positions.shape[0]}, got {centers_arr.shape}")
        if radii_arr.shape != centers_arr.shape[:2]:
            raise ValueError(f"radii must have shape {centers_arr.shape[:2]}, got {radii_arr.shape}")
        if not np.all(np.isfinite(centers_arr)):
            raise ValueError("centers must be finite")
        if not np.all(np.isfinite(radii_arr)) or np.any(radii_arr < 0):
            raise ValueError("radii must be finite and >= 0")
        return clearances_batch(positions, centers_arr, radii_arr)


def validate_circles(centers: ArrayLike, radii: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Circles as ``centers (K, 2)`` and ``radii (K,)``, finite, radii ``>= 0``; a single circle may be 1-D."""
    centers_arr = np.asarray(centers, dtype=np.float64)
    centers_arr = centers_arr.reshape(0, 2) if centers_arr.size == 0 else np.atleast_2d(centers_arr)
    radii_arr = np.atleast_1d(np.asarray(radii, dtype=np.float64))
    if centers_arr.ndim != 2 or centers_arr.shape[1] != 2:
        raise ValueError(f"centers must have shape (K, 2), got {np.shape(centers)}")
    if radii_arr.shape != (centers_arr.shape[0],):
        raise ValueError(f"radii must have shape ({centers_arr.shape[0]},), got {np.shape(radii)}")
    if not np.all(np.isfinite(centers_arr)):
        raise ValueError("centers must be finite")
    if not np.all(np.isfinite(radii_arr)) or np.any(radii_arr < 0):
        raise ValueError(f"radii must be finite and >= 0, got {radii_arr.tolist()}")
    return centers_arr, radii_arr
