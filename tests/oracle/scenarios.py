"""The ``strict`` protocol's sampler as it was written in numpy and plain Python (the package draws it compiled,
``kernels.sample_strict_rows``): the test oracle of bit-identical draws."""

from __future__ import annotations

import numpy as np

from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.scenarios import Instance, StrictSampling, _is_feasible_one


def draw_candidates(rng: np.random.Generator, n: int, n_joints: int, sampling: StrictSampling) -> Instance:
    """``n`` unfiltered candidates, batched."""
    c = sampling.coordinate_range
    k = sampling.n_obstacles
    q0 = rng.uniform(-np.pi, np.pi, size=(n, n_joints))
    goal = rng.uniform(-c, c, size=(n, 2))
    centers = rng.uniform(-c, c, size=(n, k, 2))
    speed = rng.uniform(*sampling.speed_range, size=(n, k))
    heading = rng.uniform(-np.pi, np.pi, size=(n, k))
    velocities = np.stack((np.cos(heading), np.sin(heading)), axis=-1) * speed[..., None]
    return Instance(q0, goal, centers, velocities, np.full((n, k), sampling.radius), name="random-strict")


def sample_strict_instance(rng: np.random.Generator, arm: PlanarArm, sampling: StrictSampling
                           ) -> tuple[Instance, int]:
    """One feasible instance, one candidate drawn at a time, and the number of rejected draws."""
    for rejected in range(sampling.max_attempts):
        candidate = draw_candidates(rng, 1, arm.n_joints, sampling)
        if _is_feasible_one(arm, candidate, sampling):
            return Instance(candidate.q0[0], candidate.goal[0], candidate.centers[0], candidate.velocities[0],
                            candidate.radii[0], name="random"), rejected
    raise RuntimeError(f"no feasible instance in {sampling.max_attempts} draws")
