"""The ``crowded`` scenario's sampler (level 2) as it was written in numpy and plain Python (the package draws it
compiled, ``kernels.crowded_sampler.sample_crowded_rows``): the test oracle of bit-identical draws. The trap candidate it
builds on is copied too, so that this stays the reference whatever the package does to its trap sampler."""

from __future__ import annotations

import dataclasses

import numpy as np

from redundant_avoid_env.arm import FloatArray, PlanarArm, joint_positions_batch
from redundant_avoid_env.scenarios import Instance, TrapSampling, _is_feasible_one, crowded_sampling
from redundant_avoid_env.scenarios.crowded import _check_crowded


def _trap_candidate(rng: np.random.Generator, arm: PlanarArm, sampling: TrapSampling,
                    q0: FloatArray | None = None, goal: FloatArray | None = None) -> tuple[Instance, str]:
    """One unfiltered trap candidate (batch of one, as :func:`_is_feasible_one` takes it) and its placement;
    ``q0`` and ``goal`` given: only the obstacles are drawn, around them."""
    n = arm.n_joints
    if q0 is None or goal is None:
        q0 = rng.uniform(-np.pi, np.pi, size=n)
        goal_angle = rng.uniform(-np.pi, np.pi)
        goal_distance = rng.uniform(*sampling.goal_distance_range)
        goal = goal_distance * np.array([np.cos(goal_angle), np.sin(goal_angle)])
    else:
        goal_distance = float(np.hypot(*goal))
    placement = sampling.placements[int(rng.integers(len(sampling.placements)))]
    fraction = rng.uniform(0.35, 0.75) if placement == "base_goal" else rng.uniform(0.3, 0.7)
    offset = rng.uniform(-sampling.lateral_offset, sampling.lateral_offset)
    positions = joint_positions_batch(q0[None], arm.link_lengths)[0]
    if placement == "base_goal":
        start, end = np.zeros(2), goal
    elif placement == "ee_path":
        start, end = positions[-1], goal
    else:  # bend: from the middle joint towards its foot on the base-goal line
        start = positions[n // 2]
        axis = goal / goal_distance
        end = axis * float(np.dot(start, axis))
    line = end - start
    length = float(np.hypot(*line))
    normal = np.array([-line[1], line[0]]) / length if length > 1e-9 else np.array([0.0, 0.0])
    center = start + fraction * line + offset * normal
    k = sampling.n_obstacles
    c = sampling.filter.coordinate_range
    centers = np.vstack((center[None], rng.uniform(-c, c, size=(k - 1, 2))))
    radii = np.concatenate(([rng.uniform(*sampling.radius_range)], np.full(k - 1, sampling.other_radius)))
    speed = rng.uniform(*sampling.speed_range, size=k)
    heading = rng.uniform(-np.pi, np.pi, size=k)
    velocities = np.stack((np.cos(heading), np.sin(heading)), axis=-1) * speed[:, None]
    candidate = Instance(q0[None], goal[None], centers[None], velocities[None], radii[None], name="trap")
    return candidate, placement


def _crowded_candidate(rng: np.random.Generator, arm: PlanarArm, sampling: TrapSampling) -> Instance:
    """One unfiltered ``crowded`` candidate (batch of one): each obstacle placed by a trap rule of its own (the
    first with a radius from ``radius_range``, the others ``other_radius``), each moving in a random direction at
    a speed from ``speed_range``."""
    single = dataclasses.replace(sampling, n_obstacles=1)
    first, _ = _trap_candidate(rng, arm, single)
    q0, goal = first.q0[0], first.goal[0]
    centers, velocities, radii = [first.centers[0, 0]], [first.velocities[0, 0]], [first.radii[0, 0]]
    for _ in range(sampling.n_obstacles - 1):
        # The same start and goal: only the obstacle is drawn again (its placement, position, speed, heading).
        other, _ = _trap_candidate(rng, arm, single, q0=q0, goal=goal)
        centers.append(other.centers[0, 0])
        velocities.append(other.velocities[0, 0])
        radii.append(sampling.other_radius)
    return Instance(q0[None], goal[None], np.array(centers)[None], np.array(velocities)[None],
                    np.array(radii)[None], name="crowded")


def sample_crowded_instance(
    rng: np.random.Generator, arm: PlanarArm, sampling: TrapSampling | None = None
) -> tuple[Instance, int]:
    """One feasible ``crowded`` instance (unbatched; level 2) and how many infeasible draws were rejected.

    ``sampling`` defaults to :data:`CROWDED_MIN_OBSTACLES` obstacles at :data:`CROWDED_SPEED_RANGE`; it must
    have ``n_obstacles >= 3`` and moving obstacles (``ValueError`` before ``rng`` is touched). Filtered like
    ``trap``.
    """
    sampling = sampling or crowded_sampling()
    _check_crowded(sampling)
    for rejected in range(sampling.max_attempts):
        candidate = _crowded_candidate(rng, arm, sampling)
        if _is_feasible_one(arm, candidate, sampling.filter):
            return Instance(candidate.q0[0], candidate.goal[0], candidate.centers[0], candidate.velocities[0],
                            candidate.radii[0], name="crowded"), rejected
    raise RuntimeError(f"no feasible crowded instance in {sampling.max_attempts} draws ({sampling!r})")
