"""The compiled strict sampler (``kernels.sample_strict_rows``): the very numbers of the numpy/Python reading of
the protocol (``tests/oracle/scenarios.py``), generator states included, in the single env, the vector env's
resets and autoresets, and copies of a vector env."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from gymnasium.utils import seeding
from oracle.scenarios import sample_strict_instance as oracle_sample

from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.scenarios import (
    StrictSampling,
    bit_generator_addresses,
    sample_strict_arrays,
    sample_strict_instance,
)
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

FIELDS = ("q0", "goal", "centers", "velocities", "radii")
SAMPLINGS = [
    StrictSampling(),
    StrictSampling(n_obstacles=3, speed_range=(0.05, 0.2)),
    StrictSampling(n_obstacles=0),
    StrictSampling(n_obstacles=2, radius=1.2, start_clearance=0.8, coordinate_range=6.0),
]


@pytest.mark.parametrize("sampling", SAMPLINGS, ids=repr)
@pytest.mark.parametrize("link_lengths", [(2.0,) * 6, (3.0,) * 4, (4.0, 1.0, 1.0)])
def test_compiled_draws_are_bit_identical_to_the_reference(sampling: StrictSampling, link_lengths: tuple) -> None:
    arm = PlanarArm(link_lengths)
    ours, theirs = seeding.np_random(7)[0], seeding.np_random(7)[0]
    total_rejected = 0
    for _ in range(150):
        a, ra = sample_strict_instance(ours, arm, sampling)
        b, rb = oracle_sample(theirs, arm, sampling)
        assert ra == rb
        total_rejected += ra
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
            assert getattr(a, name).shape == getattr(b, name).shape
    assert total_rejected > 0  # the rejection loop was exercised
    # The generators advanced alike: whatever is drawn next is the same too.
    assert ours.bit_generator.state == theirs.bit_generator.state
    assert ours.random() == theirs.random()


def test_each_row_draws_from_its_own_generator() -> None:
    arm, sampling = PlanarArm(), StrictSampling(n_obstacles=2, speed_range=(0.0, 0.1))
    generators = [seeding.np_random(s)[0] for s in (3, 4, 5, 6, 7)]
    q0, goal, centers, velocities, radii, rejected = sample_strict_arrays(bit_generator_addresses(generators), arm,
                                                                          sampling)
    for e, seed in enumerate((3, 4, 5, 6, 7)):
        expected, n_rejected = oracle_sample(seeding.np_random(seed)[0], arm, sampling)
        assert rejected[e] == n_rejected
        for name, value in zip(FIELDS, (q0, goal, centers, velocities, radii), strict=True):
            np.testing.assert_array_equal(value[e], getattr(expected, name), err_msg=name)


def test_no_feasible_instance_raises_after_max_attempts_draws() -> None:
    impossible = StrictSampling(goal_margin=6.0, max_attempts=50)  # goal beyond reach - 6 and within 6 of the base
    rng, reference = np.random.default_rng(0), np.random.default_rng(0)
    with pytest.raises(RuntimeError, match="no feasible instance in 50 draws"):
        sample_strict_instance(rng, PlanarArm(), impossible)
    reference.uniform(size=50 * (6 + 2 + 2 + 1 + 1))  # 50 candidates' draws, and no more
    assert rng.bit_generator.state == reference.bit_generator.state


def _oracle_streams(seeds: list[int], sampling: StrictSampling, arm: PlanarArm) -> list:
    generators = [seeding.np_random(s)[0] for s in seeds]
    return [(lambda g=g: oracle_sample(g, arm, sampling)) for g in generators]


def _assert_loaded(env: RedundantAvoidVectorEnv, i: int, instance, rejected: int, infeasible: int) -> None:
    task = env.task
    np.testing.assert_array_equal(task.goal[i], instance.goal)
    np.testing.assert_array_equal(task.centers[i], instance.centers)
    np.testing.assert_array_equal(task.velocities[i], instance.velocities)
    np.testing.assert_allclose(task.q[i], instance.q0, atol=1e-14, rtol=0)  # (wrapped into [-π, π): rounding)
    assert infeasible == rejected


@pytest.mark.parametrize("n_obstacles", [1, 2])
def test_vector_env_resets_and_autoresets_draw_the_reference_episodes(n_obstacles: int) -> None:
    """Every episode each sub-env starts (at reset and at every autoreset) is the reference sampler's next draw
    from that sub-env's own seeded generator, with its rejected draws."""
    env = RedundantAvoidVectorEnv(6, max_episode_steps=15, action_mode="residual", n_obstacles=n_obstacles,
                                  obstacle_speed_range=(0.02, 0.1))
    sampling = env.config.sampling
    streams = _oracle_streams([10 + i for i in range(6)], sampling, env.config.arm)
    _, info = env.reset(seed=10)
    for i in range(6):
        _assert_loaded(env, i, *streams[i](), int(info["infeasible_draws"][i]))
    rng = np.random.default_rng(0)
    restarts = 0
    for _ in range(60):
        _, _, _, _, info = env.step(rng.uniform(-1, 1, (6, 6)))
        # The rows restarted by this step (NEXT_STEP) report their reset info only: the step's keys masked out.
        for i in np.flatnonzero(~info.get("_is_success", np.zeros(6, bool))):
            _assert_loaded(env, i, *streams[i](), int(info["infeasible_draws"][i]))
            restarts += 1
    assert restarts >= 6 * 3
    # A partial reset of some rows draws on from those rows' generators.
    mask = np.array([True, False, True, False, False, True])
    _, info = env.reset(options={"reset_mask": mask})
    for i in np.flatnonzero(mask):
        _assert_loaded(env, i, *streams[i](), int(info["infeasible_draws"][i]))


def test_copies_draw_their_own_generators() -> None:
    """A deepcopy or an unpickled copy continues the same episode stream from its own generators, and leaves the
    original's untouched (the generators' C addresses are not carried over)."""
    env = RedundantAvoidVectorEnv(4, max_episode_steps=10)
    env.reset(seed=0)
    env.step(np.zeros((4, 6)))
    twins = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    states = [g.bit_generator.state for g in env.sub_env_generators]
    actions = np.random.default_rng(1).uniform(-1, 1, (25, 4, 6))
    runs = []
    for twin in twins:
        goals = []
        for a in actions:
            twin.step(a)
            goals.append(twin.task.goal.copy())
        runs.append(np.array(goals))
    assert [g.bit_generator.state for g in env.sub_env_generators] == states  # the original's: untouched
    for a in actions:
        env.step(a)
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(env.task.goal, runs[0][-1])


def test_a_replaced_generator_is_drawn_from() -> None:
    env = RedundantAvoidVectorEnv(3)
    env.reset(seed=0)
    env.sub_env_generators[1] = seeding.np_random(99)[0]
    _, info = env.reset(options={"reset_mask": np.array([False, True, False])})
    expected, rejected = oracle_sample(seeding.np_random(99)[0], env.config.arm, env.config.sampling)
    _assert_loaded(env, 1, expected, rejected, int(info["infeasible_draws"][1]))
