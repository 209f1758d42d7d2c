"""The compiled ``crowded`` sampler (level 2, ``kernels.crowded_sampler.sample_crowded_rows``): the very numbers of the
numpy/Python reading of the protocol (``tests/oracle/crowded.py``), generator states included, in the sampler, the
single env and the vector env's resets and autoresets."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from oracle.crowded import sample_crowded_instance as oracle_sample

from redundant_avoid_env import LEVELS
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.kernels.crowded_sampler import bounded_integer
from redundant_avoid_env.scenarios import (
    TrapSampling,
    bit_generator_addresses,
    crowded_sampling,
    sample_crowded_instance,
)
from redundant_avoid_env.scenarios.crowded import sample_crowded_arrays
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

FIELDS = ("q0", "goal", "centers", "velocities", "radii")
LEVEL2 = "RedundantAvoidLevel2-v0"
SAMPLINGS = [
    crowded_sampling(),
    crowded_sampling(5, 0.5, (0.05, 0.3)),  # level 2's
    crowded_sampling(4, 0.8, (0.1, 0.2)),
    TrapSampling(n_obstacles=3, speed_range=(0.05, 0.1), placements=("bend", "ee_path"), lateral_offset=1.0,
                 filter=crowded_sampling().filter),
    TrapSampling(n_obstacles=3, speed_range=(0.05, 0.1), placements=("bend",), filter=crowded_sampling().filter),
]


@pytest.mark.parametrize("sampling", SAMPLINGS, ids=repr)
@pytest.mark.parametrize("link_lengths", [(2.0,) * 6, (3.0,) * 4])
def test_compiled_draws_are_bit_identical_to_the_reference(sampling: TrapSampling, link_lengths: tuple) -> None:
    arm = PlanarArm(link_lengths)
    ours, theirs = seeding.np_random(7)[0], seeding.np_random(7)[0]
    total_rejected = 0
    for _ in range(100):
        a, ra = sample_crowded_instance(ours, arm, sampling)
        b, rb = oracle_sample(theirs, arm, sampling)
        assert ra == rb
        total_rejected += ra
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
            assert getattr(a, name).shape == getattr(b, name).shape
        assert a.name == b.name == "crowded"
    assert total_rejected > 0  # the rejection loop was exercised
    assert ours.bit_generator.state == theirs.bit_generator.state  # the 32-bit buffer of integers() included
    assert ours.random() == theirs.random() and ours.integers(3) == theirs.integers(3)


def test_bounded_integer_is_numpys_integers() -> None:
    for high in (1, 2, 3, 7, 2**31 + 5):
        ours, theirs = np.random.default_rng(high), np.random.default_rng(high)
        f_double, state, f_uint32 = (int(v) for v in bit_generator_addresses([ours])[0])
        drawn = [bounded_integer(f_uint32, state, high) for _ in range(200)]
        assert drawn == [int(theirs.integers(high)) for _ in range(200)]
        assert ours.bit_generator.state == theirs.bit_generator.state


def test_each_row_draws_from_its_own_generator() -> None:
    arm, sampling = PlanarArm(), crowded_sampling(4)
    seeds = (3, 4, 5)
    generators = [seeding.np_random(s)[0] for s in seeds]
    q0, goal, centers, velocities, radii, rejected = sample_crowded_arrays(bit_generator_addresses(generators), arm,
                                                                           sampling)
    for e, seed in enumerate(seeds):
        expected, n_rejected = oracle_sample(seeding.np_random(seed)[0], arm, sampling)
        assert rejected[e] == n_rejected
        for name, value in zip(FIELDS, (q0, goal, centers, velocities, radii), strict=True):
            np.testing.assert_array_equal(value[e], getattr(expected, name), err_msg=name)


def test_bad_settings_raise_before_the_generator_is_touched() -> None:
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    with pytest.raises(ValueError, match="n_obstacles must be >= 3"):
        sample_crowded_instance(rng, PlanarArm(), crowded_sampling(2))
    assert rng.bit_generator.state == state
    impossible = TrapSampling(n_obstacles=3, speed_range=(0.05, 0.1), goal_distance_range=(11.9, 12.0),
                              max_attempts=20, filter=crowded_sampling().filter)  # the goal beyond reach - margin
    with pytest.raises(RuntimeError, match="no feasible crowded instance in 20 draws"):
        sample_crowded_instance(rng, PlanarArm(), impossible)


def test_level2_episodes_are_the_references() -> None:
    """The level's resets, in the single env and in the vector env's autoresets, load the reference's instances."""
    level = LEVELS[LEVEL2]
    arm = PlanarArm()
    sampling = crowded_sampling(level.kwargs["n_obstacles"], 0.5, level.kwargs["obstacle_speed_range"])
    env = gym.make(LEVEL2)
    reference = seeding.np_random(21)[0]
    for episode in range(3):
        _, info = env.reset(seed=21 if episode == 0 else None)
        expected, rejected = oracle_sample(reference, arm, sampling)
        task = env.unwrapped.task
        assert info["infeasible_draws"] == rejected
        np.testing.assert_array_equal(task.q[0], expected.q0)
        np.testing.assert_array_equal(task.centers[0], expected.centers)
    venv = RedundantAvoidVectorEnv(num_envs=3, max_episode_steps=5, autoreset_mode=AutoresetMode.SAME_STEP,
                                   **level.kwargs)
    streams = [seeding.np_random(30 + i)[0] for i in range(3)]
    _, info = venv.reset(seed=30)
    checked = 0
    for step in range(12):
        started = np.ones(3, bool) if step == 0 else info.get("_final_info", np.zeros(3, bool))
        for i in np.flatnonzero(started):
            expected, rejected = oracle_sample(streams[i], arm, sampling)
            assert info["infeasible_draws"][i] == rejected
            np.testing.assert_array_equal(venv.task.velocities[i], expected.velocities)
            np.testing.assert_array_equal(venv.task.goal[i], expected.goal)
            checked += 1
        *_, info = venv.step(np.zeros((3, 6), np.float32))
    assert checked >= 3 + 3  # the first episodes and at least one autoreset of each sub-env
