"""The scenario registry: names resolve to objects, unknown names are refused early, a new scenario plugs in."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env  # noqa: F401  (registers the envs)
from redundant_avoid_env.config import EnvConfig
from redundant_avoid_env.scenarios import (
    ENV_SCENARIO_NAMES,
    NAMED_SCENARIOS,
    Instance,
    SampledScenario,
    Scenario,
    get_scenario,
    register_scenario,
    scenario_names,
    unregister_scenario,
)
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv


@dataclass(frozen=True)
class BehindTheGoal(SampledScenario):
    """A toy scenario: a random start, the goal on the x axis, one obstacle halfway to it (static)."""

    def sample(self, rng: np.random.Generator, settings, pins) -> tuple[Instance, int]:
        q0 = rng.uniform(-np.pi, np.pi, settings.arm.n_joints)
        goal = np.array([rng.uniform(5.0, 9.0), 0.0])
        k = settings.n_obstacles
        centers = np.zeros((k, 2))
        centers[0] = goal / 2 + np.array([0.0, 1.0])
        centers[1:] = 30.0  # the other slots far away
        return Instance(q0, goal, centers, np.zeros((k, 2)), np.full(k, settings.obstacle_radius)), 0


@pytest.fixture
def toy() -> Iterator[str]:
    register_scenario(BehindTheGoal("behind_the_goal", "toy", min_obstacles=1))
    yield "behind_the_goal"
    unregister_scenario("behind_the_goal")


def test_the_package_registers_its_scenarios_in_order() -> None:
    assert scenario_names() == ENV_SCENARIO_NAMES
    # The package's scenarios, in the order the error messages list them (a new one adds to the end).
    assert ENV_SCENARIO_NAMES[:11] == (*NAMED_SCENARIOS, "random", "random_report", "trap", "trap_moving", "crowded")
    for name in ENV_SCENARIO_NAMES:
        scenario = get_scenario(name)
        assert isinstance(scenario, Scenario) and scenario.name == name
        assert scenario.info()["name"] == name
    assert get_scenario("random").compiled and get_scenario("random").min_obstacles == 0
    assert not get_scenario("trap").compiled and get_scenario("crowded").min_obstacles == 3
    assert get_scenario("free").fixed is NAMED_SCENARIOS["free"] and get_scenario("trap").fixed is None
    assert get_scenario("moving").moving and not get_scenario("free").moving and not get_scenario("trap").moving


@pytest.mark.parametrize("name", ["nope", "", None, 3, ["random"]])
def test_an_unknown_name_is_a_value_error_naming_the_allowed_ones(name: object) -> None:
    with pytest.raises(ValueError, match=r"scenario must be one of \('free', .*'crowded'.*\), got") as error:
        get_scenario(name)
    assert all(n in str(error.value) for n in ENV_SCENARIO_NAMES)
    with pytest.raises(ValueError, match="scenario must be one of"):
        EnvConfig(scenario=name)  # type: ignore[arg-type]
    env = gym.make("RedundantAvoid-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"options\['scenario'\] must be one of \('free'"):
        env.reset(options={"scenario": name})


def test_registering_refuses_a_taken_name_and_a_non_scenario() -> None:
    with pytest.raises(ValueError, match="'trap' is already registered"):
        register_scenario(BehindTheGoal("trap"))
    with pytest.raises(ValueError, match="Scenario protocol"):
        register_scenario(object())  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="min_obstacles"):
        register_scenario(BehindTheGoal("negative", min_obstacles=-1))
    assert scenario_names() == ENV_SCENARIO_NAMES  # nothing was added
    with pytest.raises(ValueError, match="scenario must be one of"):
        unregister_scenario("behind_the_goal")


def test_a_registered_scenario_runs_in_gym_make_and_the_vector_env(toy: str) -> None:
    assert toy in scenario_names()
    with pytest.raises(ValueError, match=f"n_obstacles must be >= 1 for the named scenario '{toy}'"):
        EnvConfig(scenario=toy, n_obstacles=0)
    env = gym.make("RedundantAvoid-v0", scenario=toy, n_obstacles=2)
    _, info = env.reset(seed=7)
    assert info["infeasible_draws"] == 0
    for _ in range(5):
        env.step(env.action_space.sample())
    again, _ = env.reset(seed=7)
    second, _ = gym.make("RedundantAvoid-v0", scenario=toy, n_obstacles=2).reset(seed=7)
    np.testing.assert_array_equal(again, second)  # same seed, same instance
    venv = RedundantAvoidVectorEnv(3, scenario=toy, n_obstacles=2)
    observations, infos = venv.reset(seed=7)
    np.testing.assert_allclose(observations[0], second, atol=1e-6)  # sub-env 0 is the single env of seed 7
    for _ in range(3):
        venv.step(np.zeros((3, 6), np.float32))
    # Selected per reset, from an env of another scenario.
    other = gym.make("RedundantAvoid-v0", n_obstacles=2)
    pinned, _ = other.reset(seed=7, options={"scenario": toy})
    np.testing.assert_array_equal(pinned, second)


def test_a_scenario_without_a_sampler_says_so(toy: str) -> None:
    register_scenario(SampledScenario("empty"))
    try:
        env = gym.make("RedundantAvoid-v0", scenario="empty")
        with pytest.raises(NotImplementedError, match="'empty' does not say how it samples"):
            env.reset(seed=0)
    finally:
        unregister_scenario("empty")
