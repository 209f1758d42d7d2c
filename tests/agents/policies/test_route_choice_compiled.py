"""The route-choice policy's compiled decision path against its numpy twin (``tests/oracle/route_choice.py``): the
same inputs, choices and actions to the bit, on observations from seeded level-1 rollouts of the shipped network."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from oracle import route_choice as oracle

from agents.policies.registry import resolve_policy
from agents.policies.route_choice import RouteChoicePolicy, ViaPoints, goal_frame_features
from agents.training.route_choice import level_config
from redundant_avoid_env.observation import OBSTACLE_FIELDS, OBSTACLE_SLOT_SIZE
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

MODEL = Path(__file__).resolve().parents[3] / "models" / "level1_route_choice"
LEVEL1 = "RedundantAvoidLevel1-v0"


def _bits(x: np.ndarray) -> np.ndarray:
    """float32 as its bit patterns (``-0.0`` and ``0.0`` apart, NaN equal to itself)."""
    return np.ascontiguousarray(x, dtype=np.float32).view(np.uint32)


@pytest.fixture(scope="module")
def rollout() -> tuple[RouteChoicePolicy, np.ndarray]:
    """The shipped network's policy and 2000 observations of its own closed loop (50 sub-envs x 40 steps,
    validation seed 5000), each step's batch checked against the oracle as it goes."""
    venv = RedundantAvoidVectorEnv(num_envs=50, config=level_config(LEVEL1))
    policy = resolve_policy(MODEL).build(venv)
    assert isinstance(policy, RouteChoicePolicy)
    obs, _ = venv.reset(seed=5000)
    seen = []
    for _ in range(40):
        seen.append(obs)
        choice, action = oracle.decide(policy, policy.scores, obs)
        got = policy(obs)
        np.testing.assert_array_equal(policy.last_choice, choice)
        np.testing.assert_array_equal(_bits(got), _bits(action))
        obs, *_ = venv.step(got)
    venv.close()
    return policy, np.concatenate(seen)


def test_inputs_are_the_numpy_features_to_the_bit(rollout: tuple[RouteChoicePolicy, np.ndarray]) -> None:
    policy, obs = rollout
    expected = oracle.goal_frame_features(policy.layout, policy.link_lengths, obs)
    np.testing.assert_array_equal(_bits(policy.inputs(obs)), _bits(expected))
    features, _ = goal_frame_features(policy.layout, policy.link_lengths, obs)  # what the training reads
    np.testing.assert_array_equal(_bits(features), _bits(expected))


def test_choices_and_actions_are_the_numpy_paths_to_the_bit(rollout: tuple[RouteChoicePolicy, np.ndarray]) -> None:
    policy, obs = rollout
    choice, action = oracle.decide(policy, policy.scores, obs)
    got = policy(obs)
    assert len(np.unique(choice)) > 3  # the network's choices vary over these states
    np.testing.assert_array_equal(policy.last_choice, choice)
    np.testing.assert_array_equal(_bits(got), _bits(action))
    np.testing.assert_array_equal(policy.choose(obs), choice)


@pytest.mark.parametrize("option", range(ViaPoints().n_options))
def test_every_option_commands_as_the_numpy_path(rollout: tuple[RouteChoicePolicy, np.ndarray], option: int) -> None:
    policy, obs = rollout
    forced = np.full(len(obs), option)
    _, expected = oracle.decide(policy, lambda x: np.eye(policy.settings.n_options)[forced], obs)
    np.testing.assert_array_equal(_bits(policy.command(obs, forced)), _bits(expected))


def test_rows_without_obstacles_and_observation_inputs(rollout: tuple[RouteChoicePolicy, np.ndarray]) -> None:
    """Rows whose slots are all empty (every option is the goal), and a chooser reading the observation."""
    policy, obs = rollout
    rows = obs[:200].copy()
    start = policy.layout.slices["obstacles"].start
    for k in range(policy.layout.n_obstacles):
        rows[::2, start + OBSTACLE_SLOT_SIZE * k + OBSTACLE_FIELDS["present"]] = 0.0
    rng = np.random.default_rng(7)
    scores = rng.normal(size=(len(rows), policy.settings.n_options))
    settings = ViaPoints(policy.settings.margins, policy.settings.switch_radius, "observation")
    for chooser in (policy, RouteChoicePolicy(level_config(LEVEL1), lambda x: scores, settings)):
        choice, action = oracle.decide(chooser, chooser.scores, rows)
        np.testing.assert_array_equal(_bits(chooser(rows)), _bits(action))
        np.testing.assert_array_equal(chooser.last_choice, choice)


def test_a_choice_out_of_range_is_refused(rollout: tuple[RouteChoicePolicy, np.ndarray]) -> None:
    policy, obs = rollout
    with pytest.raises(ValueError, match="choice"):
        policy.command(obs[:3], np.array([0, 1, policy.settings.n_options]))
    with pytest.raises(ValueError, match="choice"):
        policy.command(obs[:3], np.array([0, 1]))
    with pytest.raises(ValueError, match="observations"):
        policy.command(obs[:3, :-1], np.array([0, 1, 2]))


def test_angular_options_command_as_their_definition(rollout: tuple[RouteChoicePolicy, np.ndarray]) -> None:
    """With ``angles`` (30°, 90°, 150°), every option's compiled target and command is the definition's
    ``c + (r + m) (cos θ û ± sin θ p̂)`` (written option by option in the oracle), and the 90° block is the
    default options' own, to the bit."""
    policy, obs = rollout
    rows = obs[:300]
    settings = ViaPoints(policy.settings.margins, policy.settings.switch_radius, "goal_frame", (30.0, 90.0, 150.0))
    assert settings.n_options == 1 + 2 * 3 * len(settings.margins)
    chooser = RouteChoicePolicy(level_config(LEVEL1), lambda x: np.zeros((len(x), settings.n_options)), settings)
    m = len(settings.margins)
    for option in range(settings.n_options):
        forced = np.full(len(rows), option)
        _, expected = oracle.decide(chooser, lambda x, f=forced: np.eye(settings.n_options)[f], rows)
        np.testing.assert_allclose(chooser.command(rows, forced), expected, rtol=0, atol=1e-6)
        side, within = divmod(option - 1, 3 * m)
        if option > 0 and within // m == 1:  # the 90° block: the default options' command to the bit
            default = 1 + side * m + within % m
            np.testing.assert_array_equal(_bits(chooser.command(rows, forced)),
                                          _bits(policy.command(rows, np.full(len(rows), default))))
    # The numpy vias (the labels' expert) agree with the definition.
    layout = policy.layout
    o = rows.astype(np.float64)
    slots = layout.obstacles(o)
    args = (layout.end_effector(o), layout.goal(o), slots.centers, slots.radii, slots.active)
    np.testing.assert_allclose(settings.vias(*args), oracle.vias(settings.margins, *args, settings.angles),
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ViaPoints().vias(*args), oracle.vias(ViaPoints().margins, *args))


@pytest.mark.parametrize("angles", [(), (0.0,), (180.0,), (float("nan"),), ("a",), (30.0, -10.0)])
def test_bad_angles_are_refused(angles: tuple) -> None:
    with pytest.raises(ValueError, match="angles"):
        ViaPoints(angles=angles)
