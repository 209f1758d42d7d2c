"""Tests of the Gymnasium env ``RedundantAvoid-v0`` (:mod:`redundant_avoid_env.env`): registration, the Gymnasium
and SB3 checkers, determinism, the residual mode against the analytic controller, scenarios, input validation,
observation and info contents, termination, pickling and subprocess vector envs, SB3 integration and rendering."""

from __future__ import annotations

import csv
import functools
import json
import pickle
import re
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from gymnasium.utils.env_checker import data_equivalence
from oracle.task import task_link_features
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import SubprocVecEnv

import redundant_avoid_env  # noqa: F401  (registers RedundantAvoid-v0)
from redundant_avoid_env import NAMED_SCENARIOS, EnvConfig, RedundantAvoidEnv
from redundant_avoid_env.config import scenario_name
from redundant_avoid_env.controller import ControllerConfig, NullSpaceController
from redundant_avoid_env.evaluation import rollout_strict
from redundant_avoid_env.scenarios import Instance

REPO_ROOT = Path(__file__).resolve().parents[2]
ENV_ID = "RedundantAvoid-v0"
FULL_ENV_ID = "redundant_avoid_env:RedundantAvoid-v0"
N_JOINTS = 6
LINK = 2.0
REACH = 12.0
MAX_STEPS = 200
MODES = ("joint_velocity", "residual")
#: A fixed sequence of random actions, long enough for a whole episode.
ACTIONS = np.random.default_rng(20240613).uniform(-1.0, 1.0, size=(MAX_STEPS, N_JOINTS)).astype(np.float32)
ZERO = np.zeros(N_JOINTS, dtype=np.float32)
#: A pinned instance: the straight arm (along +y) with a static obstacle just right of its middle, goal far away.
IN_THE_WAY = {"q0": np.zeros(N_JOINTS), "goal": [-6.0, -6.0], "centers": [[2.0, 6.0]], "radii": [0.5]}
SWEEP_RIGHT = np.array([-1.0, 0, 0, 0, 0, 0], np.float32)  # the straight arm turns clockwise, into the obstacle
COLLIDING_ACTIONS = np.concatenate((np.tile(SWEEP_RIGHT, (8, 1)), ACTIONS[8:]))
# Every value a NumPy number (flags 0-d bool arrays, listed by their dtype here) or array: clients that batch info
# into tensors (TorchRL) need a dtype, and Gymnasium's vector envs batch these by their dtype.
INFO_TYPES: dict[str, type] = {
    "is_success": np.bool_,
    "goal_reached": np.bool_,
    "is_collision": np.bool_,
    "cost": np.float64,
    "n_collisions": np.int64,
    "collided": np.bool_,
    "min_clearance": np.float64,
    "episode_min_clearance": np.float64,
    "goal_distance": np.float64,
    "path_length": np.float64,
    "critical_link": np.int64,
    "lambda": np.float64,
    "controller_action": np.ndarray,
    "reward_progress": np.float64,
    "reward_success": np.float64,
    "reward_collision": np.float64,
    "reward_action": np.float64,
    "reward_smoothness": np.float64,
    "reward_proximity": np.float64,
    "scenario": np.int64,
    "infeasible_draws": np.int64,
}
REWARD_TERMS = ("reward_progress", "reward_success", "reward_collision", "reward_action", "reward_smoothness",
                "reward_proximity")


@pytest.fixture(autouse=True)
def _headless_sdl(monkeypatch: pytest.MonkeyPatch) -> None:
    # Gymnasium's check_env builds a human-mode copy of every env with a spec: it must work without a screen.
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")






def assert_same_transitions(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for t, (x, y) in enumerate(zip(a, b, strict=True)):
        assert data_equivalence(x, y, exact=True), f"transition {t} differs:\n{x}\n{y}"


def ee_of(q: np.ndarray) -> np.ndarray:
    """End-effector of the six-link arm, independently of the library: zero configuration along +y, positive
    angles counter-clockwise."""
    angles = np.cumsum(q)
    return LINK * np.array([-np.sum(np.sin(angles)), np.sum(np.cos(angles))])


def wrap(angle: np.ndarray) -> np.ndarray:
    return np.mod(angle + np.pi, 2 * np.pi) - np.pi


# ----------------------------------------------------------------------------------------------------------
# Registration
# ----------------------------------------------------------------------------------------------------------


def test_make_after_import_and_spec(make_env: Any) -> None:
    env = make_env()
    assert isinstance(env.unwrapped, RedundantAvoidEnv)
    assert env.spec is not None and env.spec.id == ENV_ID
    assert env.spec.max_episode_steps == MAX_STEPS
    assert env.action_space.shape == (N_JOINTS,)
    env.close()


def test_make_with_module_prefix_in_fresh_subprocess(tmp_path: Path) -> None:
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'redundant_avoid_env' not in sys.modules\n"
        f"env = gym.make({FULL_ENV_ID!r})\n"
        "obs, info = env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "print(type(env.unwrapped).__name__, env.spec.max_episode_steps, obs.shape)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["RedundantAvoidEnv", str(MAX_STEPS), "(30,)"]


@pytest.mark.parametrize("mode", MODES)
def test_episode_truncates_at_200_steps(make_env: Any, mode: str) -> None:
    # "failure" never reaches its goal (residual), a zero joint velocity never moves (joint_velocity).
    env = make_env(scenario="failure", action_mode=mode)
    env.reset(seed=0)
    for t in range(1, MAX_STEPS + 1):
        _, _, terminated, truncated, _ = env.step(ZERO)
        assert not terminated
        assert truncated == (t == MAX_STEPS), t
    env.reset(seed=0)  # the time limit restarts
    assert env.step(ZERO)[3] is False


# ----------------------------------------------------------------------------------------------------------
# Checkers
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
@pytest.mark.parametrize("mode", MODES)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(make_env: Any, mode: str, render_mode: str | None) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = make_env(action_mode=mode, render_mode=render_mode)
        gym_check_env(env.unwrapped)  # also builds (and closes) a copy in every render mode, human included
        sb3_check_env(env)
        env.close()


def test_checkers_pass_in_human_mode_headless(make_env: Any) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = make_env(action_mode="residual", render_mode="human")
        gym_check_env(env.unwrapped)
        env.close()
        other = make_env(render_mode="human")
        sb3_check_env(other)
        other.close()


def test_human_env_survives_another_human_env_being_closed(make_env: Any) -> None:
    first = make_env(render_mode="human")
    first.reset(seed=0)
    second = make_env(render_mode="human")
    second.reset(seed=1)
    second.close()
    try:
        first.step(ZERO)  # renders in human mode
        assert first.render() is None
    finally:
        first.close()


# ----------------------------------------------------------------------------------------------------------
# Determinism
# ----------------------------------------------------------------------------------------------------------

DETERMINISM_CASES = [
    pytest.param({"scenario": "random"}, id="random"),
    pytest.param({"scenario": "random", "n_obstacles": 3}, id="random-3"),
    pytest.param({"scenario": "moving"}, id="moving"),
    pytest.param({"scenario": "on_path"}, id="on_path"),
    pytest.param({"scenario": "random_report"}, id="random_report"),
]


@pytest.mark.parametrize("kwargs", DETERMINISM_CASES)
@pytest.mark.parametrize("mode", MODES)
def test_same_seed_same_episode(make_env: Any, run_episode: Any, mode: str, kwargs: dict) -> None:
    env_a, env_b = make_env(action_mode=mode, **kwargs), make_env(action_mode=mode, **kwargs)
    first = run_episode(env_a, seed=7)
    assert_same_transitions(first, run_episode(env_b, seed=7))
    # The next (unseeded) episodes continue the same random stream.
    assert_same_transitions(run_episode(env_a, None, ACTIONS[:40]), run_episode(env_b, None, ACTIONS[:40]))
    # Re-seeding the used env replays the first episode.
    assert_same_transitions(first, run_episode(env_a, seed=7))


@pytest.mark.parametrize("mode", MODES)
def test_different_seeds_different_random_starts(make_env: Any, mode: str) -> None:
    env = make_env(action_mode=mode)
    observations = [env.reset(seed=seed)[0] for seed in range(5)]
    for i in range(5):
        for j in range(i):
            assert not np.array_equal(observations[i], observations[j]), (i, j)


def test_named_scenario_start_does_not_depend_on_seed(make_env: Any) -> None:
    env = make_env(scenario="moving")
    obs_0, _ = env.reset(seed=0)
    obs_1, _ = env.reset(seed=1)
    np.testing.assert_array_equal(obs_0, obs_1)


# ----------------------------------------------------------------------------------------------------------
# Residual mode with a zero action is the analytic controller
# ----------------------------------------------------------------------------------------------------------


def q_from_positions(positions: np.ndarray) -> np.ndarray:
    links = np.diff(positions, axis=0)
    absolute = np.arctan2(-links[:, 0], links[:, 1])
    return wrap(np.diff(absolute, prepend=0.0))


# A pinned instance: an obstacle heading for the base bounces off its keep-out disc (radius 0.5 + 1.0).
PINNED_BOUNCE = {
    "q0": np.deg2rad([60.0, 0.0, 0.0, -30.0, 0.0, -30.0]),
    "goal": [2.5, -7.5],
    "centers": [[4.0, 0.0]],
    "velocities": [[-0.12, 0.0]],
    "radii": [0.5],
}

RESIDUAL_CASES = [
    pytest.param({"scenario": "random"}, 0, None, id="random-seed0"),
    pytest.param({"scenario": "random"}, 1, None, id="random-seed1"),
    pytest.param({"scenario": "random", "n_obstacles": 3}, 1, None, id="random-3"),
    pytest.param({"scenario": "arm_blocked"}, 0, None, id="arm_blocked"),
    pytest.param({"scenario": "on_path", "n_obstacles": 3}, 0, None, id="on_path-3-slots"),
    pytest.param({"scenario": "moving"}, 0, None, id="moving"),
    pytest.param({"scenario": "moving_crossing"}, 0, None, id="moving_crossing"),
    pytest.param({"scenario": "failure"}, 0, None, id="failure-truncated"),
    pytest.param({"scenario": "random"}, 0, PINNED_BOUNCE, id="pinned-keepout-bounce"),
    # seed 3 reaches its goal, seed 9 does not (truncated). (Some unreachable-goal episodes, e.g. seed 0, drift
    # apart by float rounding amplified at the stretched, near-singular arm: ~3e-10 after 200 steps.)
    pytest.param({"scenario": "random_report"}, 3, None, id="random_report-seed3"),
    pytest.param({"scenario": "random_report"}, 9, None, id="random_report-seed9-truncated"),
]


@pytest.mark.parametrize(("kwargs", "seed", "options"), RESIDUAL_CASES)
def test_zero_residual_reproduces_rollout_strict(make_env: Any, kwargs: dict, seed: int, options: dict | None) -> None:
    env = make_env(action_mode="residual", **kwargs)
    env.reset(seed=seed, options=options)
    task = env.unwrapped.task
    settings = env.unwrapped.settings
    k = int(task.active[0].sum())
    assert np.all(task.active[0, :k]) and not np.any(task.active[0, k:])
    if options is not None:  # the pinned values are taken as given
        np.testing.assert_allclose(task.q[0], wrap(np.asarray(options["q0"])), atol=1e-12)
        np.testing.assert_array_equal(task.centers[0, :k], options["centers"])
    instance = Instance(task.q.copy(), task.goal.copy(), task.centers[:, :k].copy(), task.velocities[:, :k].copy(),
                        task.radii[:, :k].copy())
    keepout = task.keepout[:, :k].copy()

    env_q, env_positions, infos = [task.q[0].copy()], [task.positions[0].copy()], []
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(ZERO)
        env_q.append(env.unwrapped.task.q[0].copy())
        env_positions.append(env.unwrapped.task.positions[0].copy())
        infos.append(info)
    steps = len(infos)

    recorded: list[np.ndarray] = []
    result = rollout_strict(settings.arm, NullSpaceController(settings.arm, settings.controller_config), instance,
                            frames=MAX_STEPS, tolerance=settings.goal_tolerance, base_keepout=keepout,
                            on_frame=lambda t: recorded.append(t.positions[0].copy()))
    # Recorded once per frame, before each update: frame t sees the state after t steps.
    reference_positions = np.array(recorded)
    if terminated:
        assert result.steps_to_goal[0] == steps
        # after arrival rollout_strict freezes the arm; the frame after it holds the final state
        reference_positions = reference_positions[: steps + 1]
    else:
        assert result.steps_to_goal[0] == -1
        assert steps == MAX_STEPS
        reference_positions = np.concatenate((reference_positions, [env_positions[-1]]))  # no frame after the last
    np.testing.assert_allclose(np.array(env_positions)[: len(reference_positions)], reference_positions, atol=1e-9)
    q_error = wrap(np.array(env_q)[: len(reference_positions)] - [q_from_positions(p) for p in reference_positions])
    assert np.max(np.abs(q_error)) < 1e-9
    assert bool(result.success[0]) == infos[-1]["is_success"]
    assert bool(result.collided[0]) == infos[-1]["collided"]
    assert result.path_length[0] == pytest.approx(infos[-1]["path_length"], abs=1e-7)
    assert result.final_distance[0] == pytest.approx(infos[-1]["goal_distance"], abs=1e-9)
    assert result.min_clearance[0] == pytest.approx(infos[-1]["episode_min_clearance"], abs=1e-9)  # start included


def test_pinned_bounce_instance_really_bounces(make_env: Any) -> None:
    # Guard for the case above: the obstacle's velocity flips at the base keep-out within the episode.
    env = make_env(action_mode="residual")
    env.reset(seed=0, options=PINNED_BOUNCE)
    velocities = []
    for _ in range(40):
        env.step(ZERO)
        velocities.append(env.unwrapped.task.velocities[0, 0, 0])
    assert velocities[0] < 0 and max(velocities) > 0


@pytest.mark.parametrize("scenario", ["random", "moving"])
def test_residual_observation_tail_is_next_controller_action(make_env: Any, scenario: str) -> None:
    env = make_env(action_mode="residual", scenario=scenario, n_obstacles=2)
    obs, _ = env.reset(seed=3)
    for action in ACTIONS[:60]:
        next_obs, _, terminated, truncated, info = env.step(action)
        command = info["controller_action"]
        assert isinstance(command, np.ndarray) and command.shape == (N_JOINTS,)
        assert np.all(np.abs(command) <= 1.0)
        np.testing.assert_allclose(obs[-N_JOINTS:], command, atol=1e-6)
        obs = next_obs
        if terminated or truncated:
            break


def test_zero_residual_applies_controller_action(make_env: Any) -> None:
    env = make_env(action_mode="residual", scenario="moving")
    env.reset(seed=0)
    for _ in range(30):
        q_before = env.unwrapped.task.q[0].copy()
        info = env.step(ZERO)[4]
        step = wrap(env.unwrapped.task.q[0] - q_before)
        np.testing.assert_allclose(step, env.unwrapped.settings.max_joint_speed * info["controller_action"],
                                   atol=1e-12)


# ----------------------------------------------------------------------------------------------------------
# Named scenarios
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", [name for name in NAMED_SCENARIOS if name != "failure"])
def test_named_scenarios_succeed_with_zero_residual(make_env: Any, run_episode: Any, name: str) -> None:
    env = make_env(scenario=name, action_mode="residual")
    transitions = run_episode(env, seed=0, actions=np.zeros((MAX_STEPS, N_JOINTS), np.float32))
    assert scenario_name(transitions[0][1]["scenario"]) == name
    _, _, terminated, truncated, info = transitions[-1]
    assert terminated and not truncated
    assert bool(info["is_success"]) is True and bool(info["goal_reached"]) is True
    assert bool(info["collided"]) is False and info["n_collisions"] == 0
    assert info["episode_min_clearance"] > 0
    assert not any(t[4]["is_collision"] for t in transitions[1:])


# ----------------------------------------------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------------------------------------------

BAD_ACTIONS = [
    pytest.param(np.zeros(N_JOINTS - 1, np.float32), "shape", id="too-short"),
    pytest.param(np.zeros(N_JOINTS + 1, np.float32), "shape", id="too-long"),
    pytest.param(np.zeros((1, N_JOINTS), np.float32), "shape", id="batched"),
    pytest.param(np.float32(0.0), "shape", id="scalar"),
    pytest.param(np.array([0, 0, np.nan, 0, 0, 0], np.float32), "finite", id="nan"),
    pytest.param(np.array([0, 0, 0, 0, 0, np.inf], np.float32), "finite", id="inf"),
    pytest.param(np.array([-np.inf, 0, 0, 0, 0, 0], np.float64), "finite", id="-inf"),
    pytest.param("abcdef", "action", id="string"),
]


@pytest.mark.parametrize(("bad", "message"), BAD_ACTIONS)
@pytest.mark.parametrize("mode", MODES)
def test_bad_action_raises_and_leaves_episode_untouched(make_env: Any, run_episode: Any, mode: str, bad: Any,
                                                        message: str) -> None:
    env, reference = make_env(action_mode=mode), make_env(action_mode=mode)
    expected = run_episode(reference, seed=11, actions=ACTIONS[:40])
    obs, info = env.reset(seed=11)
    got: list[tuple] = [(obs, info)]
    with pytest.raises(ValueError, match=message):  # the very first step (through the passive checker)
        env.step(bad)
    for t, action in enumerate(ACTIONS[:40]):
        if t == 5:
            with pytest.raises(ValueError, match=message):
                env.step(bad)
        got.append(env.step(action))
        if got[-1][2] or got[-1][3]:
            break
    assert_same_transitions(got, expected)


def test_bad_actions_do_not_count_towards_the_time_limit(make_env: Any) -> None:
    env = make_env(scenario="failure")  # joint_velocity: a zero action keeps the arm still, the goal is never reached
    env.reset(seed=0)
    for t in range(1, MAX_STEPS + 1):
        if t % 40 == 1:
            for bad in (np.full(N_JOINTS, np.nan, np.float32), np.zeros(3, np.float32)):
                with pytest.raises(ValueError):
                    env.step(bad)
        assert env.step(ZERO)[3] == (t == MAX_STEPS), t
    assert env.unwrapped.task.elapsed[0] == MAX_STEPS


@pytest.mark.parametrize("mode", MODES)
def test_out_of_range_actions_are_clipped(make_env: Any, run_episode: Any, mode: str) -> None:
    rng = np.random.default_rng(5)
    raw = rng.uniform(-6.0, 6.0, size=(40, N_JOINTS)).astype(np.float32)
    raw[0] = 5.0
    raw[1] = -5.0
    clipped = np.clip(raw, -1.0, 1.0)
    expected = run_episode(make_env(action_mode=mode), 2, clipped)
    assert_same_transitions(run_episode(make_env(action_mode=mode), 2, raw), expected)


BAD_CONSTRUCTOR_ARGS = [
    ("scenario", "nowhere"),
    ("scenario", None),
    ("action_mode", "torque"),
    ("residual_scale", 0.0),
    ("residual_scale", 2.5),
    ("residual_scale", float("nan")),
    ("residual_scale", "big"),
    ("n_obstacles", -1),
    ("n_obstacles", 9),
    ("n_obstacles", 1.5),
    ("n_obstacles", True),
    ("obstacle_speed_range", (0.5, 0.1)),
    ("obstacle_speed_range", (-0.1, 0.1)),
    ("obstacle_speed_range", (0.1, 2.0)),
    ("obstacle_speed_range", (0.1,)),
    ("obstacle_speed_range", 0.1),
    ("obstacle_radius", 0.0),
    ("obstacle_radius", float("inf")),
    ("obstacle_radius", 3.5),
    ("goal_tolerance", 0.0),
    ("goal_tolerance", -0.1),
    ("goal_tolerance", 2.5),
    ("max_joint_speed", 0.0),
    ("max_joint_speed", 4.0),
    ("max_joint_speed", float("nan")),
    ("render_mode", "ansi"),
    ("render_mode", "rgb"),
    ("link_lengths", (2.0,)),
    ("link_lengths", (2.0, -1.0, 2.0)),
    ("link_lengths", (2.0, float("nan"), 2.0)),
    ("link_lengths", [[2.0, 2.0]]),
    ("controller", {"no_such_field": 1.0}),
    ("controller", 5),
    ("terminate_on_collision", "yes"),
    ("base_keepout", -1.0),
    ("workspace_half_width", 0.5),
]


@pytest.mark.parametrize(("name", "value"), BAD_CONSTRUCTOR_ARGS)
def test_bad_constructor_argument_raises_naming_it(name: str, value: Any) -> None:
    with pytest.raises(ValueError, match=re.escape(name)):
        RedundantAvoidEnv(**{name: value})


@pytest.mark.filterwarnings("ignore:.*render_mode='ansi' that is not in the possible render_modes")
@pytest.mark.parametrize(("name", "value"), [("scenario", "nowhere"), ("n_obstacles", 9), ("render_mode", "ansi")])
def test_bad_constructor_argument_through_gym_make(make_env: Any, name: str, value: Any) -> None:
    with pytest.raises(ValueError, match=re.escape(name)):
        make_env(**{name: value})


def test_named_scenario_needs_an_obstacle_slot() -> None:
    with pytest.raises(ValueError, match="n_obstacles"):
        RedundantAvoidEnv(scenario="on_path", n_obstacles=0)
    RedundantAvoidEnv(scenario="random", n_obstacles=0)  # random may have none


BAD_RESET_OPTIONS = [
    pytest.param({"no_such_option": 1}, "unknown reset options", id="unknown-key"),
    pytest.param({"scenario": "nowhere"}, "scenario", id="scenario"),
    pytest.param({"q0": np.zeros(N_JOINTS - 1)}, "q0", id="q0-shape"),
    pytest.param({"q0": np.full(N_JOINTS, np.nan)}, "q0", id="q0-nan"),
    pytest.param({"goal": [1.0, 2.0, 3.0]}, "goal", id="goal-shape"),
    pytest.param({"goal": [np.inf, 0.0]}, "goal", id="goal-inf"),
    pytest.param({"centers": [1.0, 2.0]}, "centers", id="centers-1d"),
    pytest.param({"centers": [[1.0, 2.0, 3.0]]}, "centers", id="centers-3-columns"),
    pytest.param({"centers": [[1.0, 2.0], [3.0, 4.0]]}, "centers", id="centers-too-many"),
    pytest.param({"velocities": [[0.0, 0.0], [0.0, 0.0]]}, "velocities", id="velocities-shape"),
    pytest.param({"velocities": [[2.0, 0.0]]}, "velocities", id="velocities-too-fast"),
    pytest.param({"radii": [0.5, 0.5]}, "radii", id="radii-shape"),
    pytest.param({"radii": [0.0]}, "radii", id="radii-zero"),
    pytest.param({"goal": "far"}, None, id="goal-string"),
]


@pytest.mark.parametrize(("options", "message"), BAD_RESET_OPTIONS)
def test_bad_reset_options_raise(make_env: Any, options: dict, message: str | None) -> None:
    env = make_env()
    with pytest.raises(ValueError, match=None if message is None else re.escape(message)):
        env.reset(seed=0, options=options)


def test_reset_options_pin_the_instance(make_env: Any) -> None:
    env = make_env(n_obstacles=2)
    options = {"q0": np.zeros(N_JOINTS), "goal": [3.0, 4.0], "centers": [[3.0, 6.0]], "radii": [0.7]}
    env.reset(seed=0, options=options)
    task = env.unwrapped.task
    np.testing.assert_array_equal(task.q[0], 0.0)
    np.testing.assert_array_equal(task.goal[0], [3.0, 4.0])
    np.testing.assert_array_equal(task.centers[0, 0], [3.0, 6.0])
    np.testing.assert_array_equal(task.velocities[0, 0], [0.0, 0.0])  # velocities default to static
    assert task.radii[0, 0] == 0.7
    assert list(task.active[0]) == [True, False]
    # default radius for pinned centres without radii
    env.reset(seed=0, options={"centers": [[3.0, 6.0], [-3.0, 6.0]]})
    np.testing.assert_array_equal(env.unwrapped.task.radii[0], [0.5, 0.5])


def test_step_before_reset_raises_reset_needed(make_env: Any) -> None:
    with pytest.raises(gym.error.ResetNeeded):
        RedundantAvoidEnv().step(ZERO)
    with pytest.raises(gym.error.ResetNeeded):
        make_env().step(ZERO)


# ----------------------------------------------------------------------------------------------------------
# Observation
# ----------------------------------------------------------------------------------------------------------

OBSERVATION_CASES = [
    pytest.param({"scenario": "random"}, id="random-1-jv"),
    pytest.param({"scenario": "random", "n_obstacles": 3, "action_mode": "residual"}, id="random-3-residual"),
    pytest.param({"scenario": "random", "n_obstacles": 3, "obstacle_speed_range": (0.5, 1.0)}, id="random-3-fast"),
    pytest.param({"scenario": "random", "n_obstacles": 0}, id="random-0"),
    pytest.param({"scenario": "arm_blocked", "n_obstacles": 3, "action_mode": "residual"}, id="arm_blocked-3"),
    pytest.param({"scenario": "random_report", "n_obstacles": 2}, id="random_report-2"),
]


@pytest.mark.parametrize("kwargs", OBSERVATION_CASES)
def test_observations_stay_in_space(make_env: Any, kwargs: dict) -> None:
    env = make_env(**kwargs)
    space = env.observation_space
    n_obstacles = kwargs.get("n_obstacles", 1)
    expected_size = 3 * N_JOINTS + 6 + 6 * n_obstacles + (N_JOINTS if kwargs.get("action_mode") == "residual" else 0)
    assert space.shape == (expected_size,) and space.dtype == np.float32
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    checked = 0
    for _ in range(250):
        assert obs.dtype == np.float32 and obs.shape == space.shape
        assert np.all(np.isfinite(obs))
        assert space.contains(obs), obs
        checked += 1
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1.5, 1.5, N_JOINTS).astype(np.float32))
        if terminated or truncated:
            obs, _ = env.reset()
    assert checked == 250


def test_observation_layout_of_a_pinned_instance(make_env: Any) -> None:
    env = make_env(action_mode="residual", n_obstacles=2)
    options = {"q0": np.zeros(N_JOINTS), "goal": [3.0, 4.0], "centers": [[3.0, 6.0]], "velocities": [[0.05, -0.02]],
               "radii": [0.5]}
    obs, info = env.reset(seed=0, options=options)
    n = N_JOINTS
    np.testing.assert_allclose(obs[:n], 1.0)  # cos 0
    np.testing.assert_allclose(obs[n:2 * n], 0.0)  # sin 0
    np.testing.assert_allclose(obs[2 * n:2 * n + 2], [0.0, 1.0], atol=1e-7)  # end-effector (0, 12) / 12
    np.testing.assert_allclose(obs[2 * n + 2:2 * n + 4], [3.0 / REACH, 4.0 / REACH], rtol=1e-6)
    np.testing.assert_allclose(obs[2 * n + 4:2 * n + 6], [3.0 / REACH, -8.0 / REACH], rtol=1e-6)
    slot0 = obs[2 * n + 6:2 * n + 12]
    np.testing.assert_allclose(slot0, [3.0 / REACH, -6.0 / REACH, 0.05, -0.02, 0.5, 1.0], rtol=1e-6)
    np.testing.assert_array_equal(obs[2 * n + 12:2 * n + 18], 0.0)  # padding slot
    # straight arm along +y, obstacle of radius 0.5 at (3, 6): per-link clearances
    clearance = np.sqrt([25.0, 13.0, 9.0, 9.0, 13.0, 25.0]) - 0.5
    np.testing.assert_allclose(obs[2 * n + 18:3 * n + 18], clearance, rtol=1e-6)
    assert info["min_clearance"] == pytest.approx(2.5)
    assert info["goal_distance"] == pytest.approx(np.hypot(3.0, 8.0))
    controller = obs[3 * n + 18:]
    assert controller.shape == (n,) and np.all(np.abs(controller) <= 1.0)

    # after a random step, the trigonometric and end-effector parts follow q
    env.step(ACTIONS[0])
    q = env.unwrapped.task.q[0]
    obs = env.unwrapped.task.observe()[0]
    np.testing.assert_allclose(obs[:n], np.cos(q), atol=1e-6)
    np.testing.assert_allclose(obs[n:2 * n], np.sin(q), atol=1e-6)
    np.testing.assert_allclose(obs[2 * n:2 * n + 2], ee_of(q) / REACH, atol=1e-6)


def test_padding_slots_are_zero_for_a_named_scenario(make_env: Any, run_episode: Any) -> None:
    env = make_env(scenario="moving", n_obstacles=3, action_mode="residual")
    transitions = run_episode(env, seed=0, actions=np.zeros((MAX_STEPS, N_JOINTS), np.float32))
    base = 3 * N_JOINTS - N_JOINTS + 6  # 2n + 6
    for t in transitions:
        obs = t[0]
        assert obs[base + 5] == 1.0 and obs[base + 4] == pytest.approx(0.5)
        np.testing.assert_array_equal(obs[base + 6:base + 18], 0.0)


# ----------------------------------------------------------------------------------------------------------
# Info
# ----------------------------------------------------------------------------------------------------------


def check_info_episode(transitions: list[tuple], goal_tolerance: float = 0.1) -> int:
    """Assert the documented info contents over an episode; returns its number of collision steps."""
    reset_info = transitions[0][1]
    assert {"scenario", "infeasible_draws", "goal_distance", "min_clearance"} <= set(reset_info)
    assert isinstance(reset_info["infeasible_draws"], np.int64) and reset_info["infeasible_draws"] >= 0
    previous = {"n_collisions": int(reset_info["min_clearance"] < 0), "collided": reset_info["min_clearance"] < 0,
                "episode_min_clearance": reset_info["min_clearance"], "path_length": 0.0}
    collisions = 0
    for t, (_, reward, terminated, truncated, info) in enumerate(transitions[1:], start=1):
        assert set(INFO_TYPES) <= set(info), set(INFO_TYPES) - set(info)
        for key, kind in INFO_TYPES.items():
            if kind is np.bool_:
                assert type(info[key]) is np.ndarray and info[key].shape == () and info[key].dtype == kind, key
            else:
                assert type(info[key]) is kind, (key, type(info[key]))
        assert isinstance(reward, float)
        assert reward == pytest.approx(sum(info[k] for k in REWARD_TERMS), abs=1e-12)
        assert info["cost"] == float(info["is_collision"])
        assert info["is_collision"] == (info["min_clearance"] < 0)
        assert info["reward_collision"] == (-2.0 if info["is_collision"] else 0.0)
        assert info["reward_action"] <= 0.0 and info["reward_smoothness"] <= 0.0
        assert info["reward_proximity"] == 0.0  # proximity_penalty is off by default
        if t == 1:
            assert info["reward_smoothness"] == 0.0
        assert info["goal_reached"] == (info["goal_distance"] < goal_tolerance)
        assert info["is_success"] == (info["goal_reached"] and not info["collided"])
        assert terminated == info["goal_reached"]  # terminate_on_collision is off
        assert info["n_collisions"] == previous["n_collisions"] + info["is_collision"]
        assert info["collided"] == (previous["collided"] or info["is_collision"])
        assert info["episode_min_clearance"] == min(previous["episode_min_clearance"], info["min_clearance"])
        assert info["path_length"] >= previous["path_length"]
        assert -1 <= info["critical_link"] < N_JOINTS
        assert 0.0 <= info["lambda"] <= 1.0
        assert info["controller_action"].shape == (N_JOINTS,)
        previous = {key: info[key] for key in previous}
        collisions += info["is_collision"]
        if terminated or truncated:
            break
    return collisions


@pytest.mark.parametrize("mode", MODES)
def test_info_contents_and_cumulative_counters(make_env: Any, run_episode: Any, mode: str) -> None:
    # the arm is first swept into the obstacle in its way, then driven at random: the episode has collisions
    collisions = check_info_episode(run_episode(make_env(action_mode=mode), 0, COLLIDING_ACTIONS, options=IN_THE_WAY))
    assert collisions > 0
    check_info_episode(run_episode(make_env(scenario="random", n_obstacles=3, action_mode=mode), seed=4))
    check_info_episode(run_episode(make_env(scenario="random_report", action_mode=mode), seed=2))
    successful = run_episode(make_env(scenario="free", action_mode="residual"), seed=0, actions=np.zeros((200, 6)))
    check_info_episode(successful)
    assert successful[-1][4]["reward_success"] == 10.0


# ----------------------------------------------------------------------------------------------------------
# terminate_on_collision
# ----------------------------------------------------------------------------------------------------------



@pytest.mark.parametrize("terminate", [True, False])
def test_terminate_on_collision_when_driving_into_an_obstacle(make_env: Any, terminate: bool) -> None:
    env = make_env(terminate_on_collision=terminate)
    _, info = env.reset(seed=0, options=IN_THE_WAY)
    assert info["min_clearance"] > 0
    for t in range(1, 20):  # noqa: B007 - t is used after the loop
        _, reward, terminated, truncated, info = env.step(SWEEP_RIGHT)
        if info["is_collision"]:
            break
        assert not terminated
    else:
        pytest.fail("the arm never reached the obstacle")
    assert t > 1
    assert terminated is terminate and truncated is False
    assert info["n_collisions"] == 1 and bool(info["collided"]) is True and info["cost"] == 1.0
    assert bool(info["is_success"]) is False
    if not terminate:
        assert env.step(SWEEP_RIGHT)[2] is False  # the episode goes on


def test_terminate_on_collision_with_an_obstacle_pinned_on_a_link(make_env: Any) -> None:
    env = make_env(terminate_on_collision=True)
    options = {"q0": np.zeros(N_JOINTS), "goal": [-6.0, -6.0], "centers": [[0.0, 6.0]], "radii": [0.5]}
    _, info = env.reset(seed=0, options=options)
    assert info["min_clearance"] < 0  # a pinned start may be in collision
    _, _, terminated, truncated, info = env.step(ZERO)
    assert terminated is True and truncated is False
    assert bool(info["is_collision"]) is True and bool(info["collided"]) is True
    assert info["n_collisions"] >= 1
    # without the flag the same start just keeps colliding
    env = make_env(terminate_on_collision=False)
    env.reset(seed=0, options=options)
    assert env.step(ZERO)[2] is False


# ----------------------------------------------------------------------------------------------------------
# Pickling and subprocess vector envs
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs", [
    {},
    {"scenario": "moving", "action_mode": "residual", "n_obstacles": 2, "residual_scale": 0.3,
     "controller": {"ee_speed": 0.4}, "render_mode": "rgb_array"},
])
def test_pickle_round_trip(make_env: Any, run_episode: Any, kwargs: dict) -> None:
    env = make_env(**kwargs)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.observation_space == env.observation_space
    assert clone.unwrapped.settings.controller_config == env.unwrapped.settings.controller_config
    assert isinstance(clone, gym.wrappers.TimeLimit)  # (the unwrapped clone's spec is not kept by EzPickle)
    assert_same_transitions(run_episode(env, seed=9, actions=ACTIONS[:20]), run_episode(clone, 9, ACTIONS[:20]))
    unwrapped_clone = pickle.loads(pickle.dumps(env.unwrapped))
    np.testing.assert_array_equal(unwrapped_clone.reset(seed=1)[0], env.reset(seed=1)[0])


def test_async_vector_env_spawn(make_env: Any) -> None:
    fns = [functools.partial(gym.make, FULL_ENV_ID, action_mode="residual")] * 2
    vec = gym.vector.AsyncVectorEnv(fns, context="spawn")
    try:
        obs, _ = vec.reset(seed=[0, 1])
        reference = make_env(action_mode="residual")
        np.testing.assert_array_equal(obs[0], reference.reset(seed=0)[0])
        np.testing.assert_array_equal(obs[1], reference.reset(seed=1)[0])
        for _ in range(3):
            obs, reward, terminated, truncated, info = vec.step(np.zeros((2, N_JOINTS), np.float32))
            assert obs.shape == (2, 36) and reward.shape == (2,)
            assert "is_success" in info
    finally:
        vec.close()


def test_sb3_subproc_vec_env() -> None:
    # "fork": the default (forkserver) makes each worker import stable_baselines3 and torch (3-8 s); pickling
    # through a fresh interpreter is covered by the spawn test above.
    vec = SubprocVecEnv([functools.partial(gym.make, FULL_ENV_ID)] * 2, start_method="fork")
    try:
        vec.seed(0)
        obs = vec.reset()
        assert obs.shape == (2, 30)
        for _ in range(3):
            obs, reward, done, infos = vec.step(np.zeros((2, N_JOINTS), np.float32))
            assert obs.shape == (2, 30) and reward.shape == (2,) and done.shape == (2,)
            assert len(infos) == 2 and "collided" in infos[0]
    finally:
        vec.close()


# ----------------------------------------------------------------------------------------------------------
# SB3 integration
# ----------------------------------------------------------------------------------------------------------

KEYWORDS = ("is_success", "collided", "n_collisions", "episode_min_clearance")


@pytest.mark.parametrize(("kwargs", "zero"), [
    pytest.param({}, False, id="collisions"),
    pytest.param({"scenario": "free", "action_mode": "residual"}, True, id="success"),
])
def test_monitor_records_info_keywords(make_env: Any, run_episode: Any, tmp_path: Path, kwargs: dict,
                                      zero: bool) -> None:
    env = Monitor(make_env(**kwargs), filename=str(tmp_path / "run"), info_keywords=KEYWORDS)
    if zero:
        transitions = run_episode(env, seed=0, actions=np.zeros_like(ACTIONS))
    else:
        transitions = run_episode(env, seed=0, actions=COLLIDING_ACTIONS, options=IN_THE_WAY)
    last_info = transitions[-1][4]
    episode = last_info["episode"]
    assert episode["l"] == len(transitions) - 1
    assert episode["r"] == pytest.approx(sum(t[1] for t in transitions[1:]), abs=1e-5)
    for key in KEYWORDS:
        assert episode[key] == last_info[key]
    assert bool(episode["is_success"]) is zero and bool(episode["collided"]) is not zero
    assert (episode["n_collisions"] > 0) is not zero
    env.close()
    with open(tmp_path / "run.monitor.csv") as handle:
        rows = list(csv.DictReader(line for line in handle if not line.startswith("#")))
    assert len(rows) == 1 and set(KEYWORDS) <= set(rows[0])
    assert rows[0]["is_success"] == str(episode["is_success"])


class ZeroModel:
    """The least a model must offer to ``evaluate_policy``."""

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        return np.zeros((observation.shape[0], N_JOINTS), dtype=np.float32), None


def test_evaluate_policy_with_a_zero_model(make_env: Any, run_episode: Any) -> None:
    expected = run_episode(make_env(scenario="free", action_mode="residual"), 0, np.zeros_like(ACTIONS))
    env = Monitor(make_env(scenario="free", action_mode="residual"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rewards, lengths = evaluate_policy(ZeroModel(), env, n_eval_episodes=2, return_episode_rewards=True)
    assert lengths == [len(expected) - 1] * 2
    assert rewards == pytest.approx([sum(t[1] for t in expected[1:])] * 2, abs=1e-5)
    mean, std = evaluate_policy(ZeroModel(), Monitor(make_env()), n_eval_episodes=2)
    assert np.isfinite(mean) and np.isfinite(std)


# ----------------------------------------------------------------------------------------------------------
# Rendering
# ----------------------------------------------------------------------------------------------------------


def test_rgb_array_frames(make_env: Any) -> None:
    env = make_env(render_mode="rgb_array", scenario="moving", action_mode="residual")
    env.reset(seed=0)
    first = env.render()
    assert isinstance(first, np.ndarray) and first.dtype == np.uint8 and first.shape == (600, 600, 3)
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 3  # not a blank image
    kept = first.copy()
    for _ in range(10):
        env.step(ZERO)
    later = env.render()
    assert later.shape == (600, 600, 3) and later.dtype == np.uint8
    assert not np.array_equal(later, first)  # the arm moved
    np.testing.assert_array_equal(first, kept)  # an earlier frame is not overwritten
    env.close()


def test_render_without_render_mode_warns_and_returns_none(make_env: Any) -> None:
    env = make_env()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.unwrapped.render() is None


@pytest.mark.parametrize("render_mode", ["rgb_array", "human"])
def test_close_twice_and_render_after_close(make_env: Any, render_mode: str) -> None:
    env = make_env(render_mode=render_mode)
    env.reset(seed=0)
    env.step(ZERO)
    env.render()
    env.close()
    env.close()
    frame = env.render()  # reopens
    if render_mode == "rgb_array":
        assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    else:
        assert frame is None
    env.reset(seed=1)
    env.step(ZERO)
    env.close()
    env.close()


def test_render_before_reset_raises() -> None:
    with pytest.raises(gym.error.ResetNeeded):
        RedundantAvoidEnv(render_mode="rgb_array").render()


@pytest.mark.parametrize("render_mode", ["rgb_array", "human"])
def test_rendering_does_not_change_the_trajectory(make_env: Any, run_episode: Any, render_mode: str) -> None:
    actions = ACTIONS[:60] if render_mode == "rgb_array" else ACTIONS[:8]  # human mode keeps 20 fps
    plain = run_episode(make_env(action_mode="residual", n_obstacles=2), seed=5, actions=actions)
    rendering = make_env(action_mode="residual", n_obstacles=2, render_mode=render_mode)
    rendered = run_episode(rendering, seed=5, actions=actions, render=True)
    rendering.close()
    assert_same_transitions(plain, rendered)


# ----------------------------------------------------------------------------------------------------------
# EnvConfig and ObservationLayout
# ----------------------------------------------------------------------------------------------------------


def test_env_config_is_the_env_arguments_validated_once(make_env: Any, run_episode: Any) -> None:
    kwargs = {"scenario": "moving", "action_mode": "residual", "n_obstacles": 2, "controller": {"ee_speed": 0.4},
              "obstacle_speed_range": [0.1, 0.2], "link_lengths": [2.0] * 6}
    config = EnvConfig(**kwargs)
    # Normalized: the same env however its arguments are spelled.
    assert config.obstacle_speed_range == (0.1, 0.2) and config.link_lengths == (2.0,) * 6
    assert config.controller == ControllerConfig(ee_speed=0.4) and config == config.with_()
    assert config == EnvConfig(**config.to_kwargs()) and hash(config) == hash(EnvConfig(**config.to_kwargs()))
    assert pickle.loads(pickle.dumps(config)) == config
    plain = json.loads(json.dumps(config.to_kwargs(plain=True)))
    assert EnvConfig(**plain) == config
    by_config = make_env(config=config)
    assert by_config.unwrapped.config == make_env(**kwargs).unwrapped.config
    clone = pickle.loads(pickle.dumps(by_config.unwrapped))  # EzPickle keeps the config's fields
    assert clone.config == config and clone.observation_space == by_config.observation_space
    assert_same_transitions(run_episode(by_config, 3, ACTIONS[:30]), run_episode(make_env(**kwargs), 3, ACTIONS[:30]))
    # The controller's joint-speed limit is tied to the action scale (a zero residual is the controller).
    assert EnvConfig(max_joint_speed=0.1).controller.max_joint_speed == 0.1
    with pytest.raises(ValueError, match="residual_scale"):
        config.with_(residual_scale=5.0)
    with pytest.raises(TypeError, match="not both"):
        RedundantAvoidEnv(config=config, n_obstacles=2)
    with pytest.raises(TypeError, match="no_such_argument"):
        make_env(no_such_argument=1)


@pytest.mark.parametrize(("name", "value"), [(n, v) for n, v in BAD_CONSTRUCTOR_ARGS if n != "render_mode"])
def test_env_config_rejects_what_the_env_rejects(name: str, value: Any) -> None:
    with pytest.raises(ValueError, match=re.escape(name)):
        EnvConfig(**{name: value})


@pytest.mark.parametrize("kwargs", [
    {},
    {"action_mode": "residual", "n_obstacles": 3},
    {"action_mode": "residual", "link_features": True, "n_obstacles": 2},
    {"link_lengths": (3.0,) * 4, "n_obstacles": 0},
    {"link_lengths": (1.5,) * 8, "action_mode": "residual", "link_features": True},
])
def test_observation_layout_builds_the_env_observation(make_env: Any, kwargs: dict) -> None:
    env = make_env(**kwargs)
    layout = env.unwrapped.observation_layout
    low, high = layout.bounds()
    np.testing.assert_array_equal(low.astype(np.float32), env.observation_space.low)
    np.testing.assert_array_equal(high.astype(np.float32), env.observation_space.high)
    # The blocks tile the observation in order.
    stops = [s.start for s in layout.slices.values()] + [layout.size]
    assert stops[0] == 0 and all(a.stop == b for a, b in zip(layout.slices.values(), stops[1:], strict=True))
    assert env.observation_space.shape == (layout.size,)
    n, rng = layout.n_joints, np.random.default_rng(1)
    obs, _ = env.reset(seed=4)
    for _ in range(60):
        task = env.unwrapped.task
        ee, reach = task.positions[:, -1], task.arm.reach
        active = task.active[..., None]
        slots = np.concatenate((np.where(active, (task.centers - ee[:, None]) / reach, 0.0),
                                np.where(active, task.velocities, 0.0),
                                np.where(task.active, task.radii, 0.0)[..., None],
                                task.active[..., None].astype(float)), axis=-1)
        blocks = {"cos_q": np.cos(task.q), "sin_q": np.sin(task.q), "end_effector": ee / reach,
                  "goal": task.goal / reach, "goal_offset": (task.goal - ee) / reach, "obstacles": slots,
                  "link_clearance": np.minimum(task.link_clearances, 5.0)}
        if layout.residual:
            blocks["controller_command"] = task.controller_command()
        if layout.link_features:
            blocks["link_features"] = task_link_features(task)
        np.testing.assert_array_equal(layout.build(**blocks)[0], obs)
        # The readers give back the state, to float32 rounding.
        np.testing.assert_allclose(layout.joint_angles(obs), wrap(task.q[0]), atol=1e-5)
        np.testing.assert_allclose(layout.goal(obs), task.goal[0], atol=1e-5)
        centers, velocities, radii, present = layout.obstacles(obs[None])
        np.testing.assert_array_equal(present[0], task.active[0])
        np.testing.assert_allclose(centers[0], np.where(task.active[0, :, None], task.centers[0], 0.0), atol=1e-4)
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, n).astype(np.float32))
        if terminated or truncated:
            obs, _ = env.reset()
    with pytest.raises(ValueError, match="build needs exactly the blocks"):
        layout.build(cos_q=np.zeros((1, n)))


def test_observation_layout_slices_are_the_documented_indices() -> None:
    n, k = N_JOINTS, 2
    layout = EnvConfig(action_mode="residual", n_obstacles=k, link_features=True).observation_layout
    documented = {"cos_q": (0, n), "sin_q": (n, 2 * n), "end_effector": (2 * n, 2 * n + 2),
                  "goal": (2 * n + 2, 2 * n + 4), "goal_offset": (2 * n + 4, 2 * n + 6),
                  "obstacles": (2 * n + 6, 2 * n + 6 + 6 * k), "link_clearance": (2 * n + 6 + 6 * k, 3 * n + 6 + 6 * k),
                  "controller_command": (3 * n + 6 + 6 * k, 4 * n + 6 + 6 * k),
                  "link_features": (4 * n + 6 + 6 * k, 4 * n + 6 + 6 * k + n * (n + 2))}
    assert {name: (s.start, s.stop) for name, s in layout.slices.items()} == documented


@pytest.mark.parametrize("link_lengths", [(3.0,) * 4, (1.5,) * 8, (4.0, 3.0, 2.0)])
def test_other_joint_counts_pass_the_checkers(make_env: Any, run_episode: Any, link_lengths: tuple) -> None:
    for mode in MODES:
        env = make_env(action_mode=mode, link_lengths=link_lengths, n_obstacles=2)
        n = len(link_lengths)
        assert env.action_space.shape == (n,)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
        transitions = run_episode(env, seed=0)
        assert len(transitions) > 1 and transitions[-1][0].shape == env.observation_space.shape


def test_named_scenarios_need_the_reports_arm(make_env: Any) -> None:
    with pytest.raises(ValueError, match="scenario 'moving' starts the report's 6-joint arm"):
        EnvConfig(scenario="moving", link_lengths=(3.0,) * 4)
    env = make_env(link_lengths=(3.0,) * 4)
    with pytest.raises(ValueError, match="link_lengths has 4 links"):
        env.reset(seed=0, options={"scenario": "on_path"})
    obs, info = env.reset(seed=0, options={"scenario": "on_path", "q0": np.zeros(4)})  # a pinned start is fine
    assert scenario_name(info["scenario"]) == "on_path" and obs.shape == env.observation_space.shape
