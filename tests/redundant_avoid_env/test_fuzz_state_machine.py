"""Fuzzing kept in the suite: hypothesis state machines over the three surfaces (``gym.make`` single env, the
vector env, the SB3 adapter) driving reset (seeds and options, valid and invalid), step (valid and invalid
actions), long runs to the time limit, render, close, deepcopy and pickle.

Invariants checked after every rule: accepted calls give finite observations inside the observation space,
finite rewards and infos; rejected calls raise ``ValueError`` and change nothing (the single env then needs a
reset: ``ResetNeeded``); truncation comes exactly at step 200; a copy continues exactly as the original.
``scripts/fuzz.py`` runs the same rules for millions of steps."""

from __future__ import annotations

import copy
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

import redundant_avoid_env  # noqa: F401  (registers RedundantAvoid-v0)
from redundant_avoid_env import RedundantAvoidVectorEnv
from redundant_avoid_env.scenarios import CROWDED_MIN_OBSTACLES, ENV_SCENARIO_NAMES

ENV_ID = "RedundantAvoid-v0"
MAX_STEPS = 200
N_ENVS = 3
MACHINE_SETTINGS = settings(max_examples=100, stateful_step_count=30, deadline=None,
                            suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
bad_number = st.sampled_from([float("nan"), float("inf"), -float("inf"), "0.5", True, 1j, None])


@st.composite
def env_kwargs(draw: Any) -> dict[str, Any]:
    n_obstacles = draw(st.integers(0, 3))
    scenarios = [s for s in ENV_SCENARIO_NAMES if s != "crowded" or n_obstacles >= CROWDED_MIN_OBSTACLES]
    scenario = draw(st.sampled_from(scenarios)) if n_obstacles else "random"
    return {
        "scenario": scenario,
        "n_obstacles": n_obstacles,
        "action_mode": draw(st.sampled_from(["joint_velocity", "residual"])),
        "residual_gate": draw(st.sampled_from(["none", "lambda", "look_ahead"])),
        "link_features": draw(st.booleans()),
        "terminate_on_collision": draw(st.booleans()),
        "controller": draw(st.sampled_from([None, {"checked_points": "every_link"}, {"avoid_task": "full"},
                                            {"damping": 0.0}, {"damping": 1e-3}])),
    }


@st.composite
def valid_options(draw: Any, n_obstacles: int) -> dict[str, Any] | None:
    if draw(st.booleans()):
        return None
    options: dict[str, Any] = {}
    scenarios = [s for s in ENV_SCENARIO_NAMES if s != "crowded" or n_obstacles >= CROWDED_MIN_OBSTACLES]
    scenarios = scenarios if n_obstacles else ["random"]
    if draw(st.booleans()):
        options["scenario"] = draw(st.sampled_from(scenarios))
    if draw(st.booleans()):
        options["q0"] = draw(st.lists(finite, min_size=6, max_size=6))
    if draw(st.booleans()):
        options["goal"] = draw(st.lists(finite, min_size=2, max_size=2))
    if draw(st.booleans()):
        k = draw(st.integers(0, n_obstacles))
        options["centers"] = draw(st.lists(st.lists(finite, min_size=2, max_size=2), min_size=k, max_size=k))
        if draw(st.booleans()):
            speed = st.floats(-1.0, 1.0)
            options["velocities"] = draw(st.lists(st.lists(speed, min_size=2, max_size=2), min_size=k, max_size=k))
        if draw(st.booleans()):
            options["radii"] = draw(st.lists(st.floats(0.05, 1.0), min_size=k, max_size=k))
    return options


@st.composite
def invalid_options(draw: Any, n_obstacles: int) -> Any:
    kind = draw(st.sampled_from(["unknown", "scenario", "q0", "q0_shape", "goal", "centers", "moving_outside",
                                 "radii", "not_a_dict"]))
    if kind == "unknown":
        return {"bogus": 1}
    if kind == "scenario":
        return {"scenario": draw(st.sampled_from(["nowhere", 3, None]))}
    if kind == "q0":
        return {"q0": [draw(bad_number)] + [0.0] * 5}
    if kind == "q0_shape":
        return {"q0": [0.0] * draw(st.sampled_from([0, 5, 7]))}
    if kind == "goal":
        return {"goal": draw(st.sampled_from([[100.0, 0.0], [0.0], [float("nan"), 0.0], ["1", "2"]]))}
    if kind == "centers":
        return {"centers": [[0.0, 5.0]] * (n_obstacles + 1)}
    if kind == "moving_outside":
        return {"centers": [[100.0, 0.0]], "velocities": [[0.5, 0.0]]} if n_obstacles else {"centers": [[0, 0]]}
    if kind == "radii":
        return {"centers": [[0.0, 5.0]], "radii": [draw(st.sampled_from([0.0, -1.0, 50.0]))]} if n_obstacles \
            else {"radii": [1.0]}
    return draw(st.sampled_from([["q0"], "q0", 3]))


bad_seeds = st.sampled_from([-1, "0", 1.5, True])


def valid_actions(draw: Any, shape: tuple[int, ...], n: int) -> list[np.ndarray]:
    """``n`` valid actions of mixed kinds, from one draw (hypothesis draws cost more than the env's steps)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return [_valid_action(rng, shape) for _ in range(n)]


def valid_action(draw: Any, shape: tuple[int, ...]) -> np.ndarray:
    return valid_actions(draw, shape, 1)[0]


def _valid_action(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    kind = rng.choice(["uniform", "extreme", "zero", "outside"], p=[0.55, 0.15, 0.15, 0.15])
    if kind == "zero":
        return np.zeros(shape, np.float32)
    if kind == "extreme":
        return rng.choice([-1.0, 1.0], size=shape).astype(np.float32)
    if kind == "outside":  # finite but outside [-1, 1]: clipped
        return rng.uniform(-1e6, 1e6, size=shape)
    return rng.uniform(-1, 1, size=shape).astype(np.float32)


def invalid_action(draw: Any, shape: tuple[int, ...]) -> Any:
    kind = draw(st.sampled_from(["nan", "inf", "shape", "none", "string", "bool", "complex"]))
    good = np.zeros(shape)
    if kind in ("nan", "inf"):
        good.flat[draw(st.integers(0, good.size - 1))] = np.nan if kind == "nan" else np.inf
        return good
    if kind == "shape":
        return np.zeros(shape[:-1] + (shape[-1] + 1,))
    if kind == "none":
        return None
    if kind == "string":
        return np.full(shape, "0.5")
    if kind == "bool":
        return np.ones(shape, dtype=bool)
    return good.astype(complex)


def snapshot(task: Any) -> list[np.ndarray]:
    return [np.copy(getattr(task, name)) for name in ("q", "goal", "centers", "velocities", "radii", "active",
                                                      "elapsed", "n_collisions", "path_length")]


def assert_same(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def check_info(info: dict[str, Any]) -> None:
    for key, value in info.items():
        if key.startswith("_") or key in ("final_info", "final_obs"):  # (final_obs: observations, None elsewhere)
            continue
        array = np.asarray(value, dtype=np.float64)
        if "min_clearance" in key:  # +inf without obstacles (documented)
            assert not np.any(np.isnan(array)), key
        else:
            assert np.all(np.isfinite(array)), (key, value)


class SingleEnvMachine(RuleBasedStateMachine):
    """``gym.make("RedundantAvoid-v0", ...)`` with its wrappers (TimeLimit, OrderEnforcing)."""

    def __init__(self) -> None:
        super().__init__()
        self.env: Any = None
        self.needs_reset = True  # never reset, or the last reset was rejected: step raises ResetNeeded
        self.ended = False  # terminated or truncated: the rules start a new episode before stepping on
        self.elapsed = 0
        self.seeded = False

    @initialize(kwargs=env_kwargs(), render=st.booleans())
    def make(self, kwargs: dict[str, Any], render: bool) -> None:
        self.kwargs = kwargs
        self.env = gym.make(ENV_ID, render_mode="rgb_array" if render else None, **kwargs)

    @property
    def task(self) -> Any:
        return self.env.unwrapped.task

    @rule(data=st.data(), seed=st.one_of(st.none(), st.integers(0, 2**31)))
    def reset_valid(self, data: Any, seed: int | None) -> None:
        options = data.draw(valid_options(self.kwargs["n_obstacles"]))
        seed = seed if seed is not None or self.seeded else 0  # OS entropy would make the rules' paths flaky
        self.seeded = True
        obs, info = self.env.reset(seed=seed, options=options)
        assert obs in self.env.observation_space and np.all(np.isfinite(obs))
        assert info["infeasible_draws"] >= 0
        self.needs_reset, self.ended, self.elapsed = False, False, 0

    @rule(data=st.data())
    def reset_invalid(self, data: Any) -> None:
        if data.draw(st.booleans()):
            seed, options = data.draw(bad_seeds), None
        else:
            seed, options = None, data.draw(invalid_options(self.kwargs["n_obstacles"]))
        before = None if self.needs_reset else snapshot(self.task)
        with pytest.raises(ValueError):
            self.env.reset(seed=seed, options=options)
        if before is not None:
            assert_same(before, snapshot(self.task))
        self.needs_reset = True

    @rule(data=st.data(), n=st.integers(1, 120))
    def run(self, data: Any, n: int) -> None:
        if self.needs_reset:
            with pytest.raises(gym.error.ResetNeeded):
                self.env.step(np.zeros(6, np.float32))
            return
        if self.ended:
            return
        for action in valid_actions(data.draw, (6,), n):
            obs, reward, terminated, truncated, info = self.env.step(action)
            self.elapsed += 1
            assert obs in self.env.observation_space and np.all(np.isfinite(obs))
            assert np.isfinite(reward)
            check_info(info)
            assert truncated == (self.elapsed >= MAX_STEPS and not terminated)
            assert self.elapsed <= MAX_STEPS
            if terminated or truncated:
                self.ended = True
                return

    @precondition(lambda self: not self.needs_reset)
    @rule(data=st.data())
    def step_invalid(self, data: Any) -> None:
        before = snapshot(self.task)
        with pytest.raises(ValueError):
            self.env.step(invalid_action(data.draw, (6,)))
        assert_same(before, snapshot(self.task))

    @precondition(lambda self: not self.needs_reset and not self.ended)
    @rule(data=st.data(), how=st.sampled_from(["deepcopy", "pickle"]), n=st.integers(1, 10))
    def copy_continues(self, data: Any, how: str, n: int) -> None:
        clone = copy.deepcopy(self.env) if how == "deepcopy" else pickle.loads(pickle.dumps(self.env))
        for action in valid_actions(data.draw, (6,), n):
            a, b = self.env.step(action), clone.step(action)
            np.testing.assert_array_equal(a[0], b[0])
            assert a[1:4] == b[1:4]
            self.elapsed += 1
            if a[2] or a[3]:
                self.ended = True
                break
        clone.close()

    @precondition(lambda self: not self.needs_reset)
    @rule()
    def render(self) -> None:
        frame = self.env.render()
        if self.env.render_mode == "rgb_array":
            assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8

    @rule()
    def close(self) -> None:
        self.env.close()  # closes the renderer only; the env keeps working (documented), twice is fine

    def teardown(self) -> None:
        if self.env is not None:
            self.env.close()


class VectorEnvMachine(RuleBasedStateMachine):
    """:class:`RedundantAvoidVectorEnv`: per-row options and masks, each autoreset mode, copies."""

    def __init__(self) -> None:
        super().__init__()
        self.venv: Any = None
        self.has_reset = False
        self.seeded = False
        #: Rows whose episode ended in the last step (NEXT_STEP restarts them next step; DISABLED needs a reset).
        self.ended = np.zeros(N_ENVS, dtype=bool)

    @initialize(kwargs=env_kwargs(), render=st.booleans(), mode=st.sampled_from(list(AutoresetMode)))
    def make(self, kwargs: dict[str, Any], render: bool, mode: AutoresetMode) -> None:
        self.kwargs = kwargs
        self.mode = mode
        self.venv = RedundantAvoidVectorEnv(num_envs=N_ENVS, render_mode="rgb_array" if render else None,
                                            autoreset_mode=mode, **kwargs)

    def _reset_ended(self, envs: list[Any]) -> None:
        """DISABLED: an ended row cannot be stepped (a ``ResetNeeded`` that changes nothing) until it is reset."""
        if self.mode != AutoresetMode.DISABLED or not np.any(self.ended):
            return
        before = snapshot(envs[0].task)
        with pytest.raises(gym.error.ResetNeeded):
            envs[0].step(np.zeros((N_ENVS, 6)))
        assert_same(before, snapshot(envs[0].task))
        first = [env.reset(options={"reset_mask": self.ended.copy()})[0] for env in envs]
        for obs in first[1:]:
            np.testing.assert_array_equal(first[0], obs)
        self.ended = np.zeros(N_ENVS, dtype=bool)

    def _step(self, envs: list[Any], action: np.ndarray) -> tuple[Any, ...]:
        """One step of ``envs`` (the env and its copies) with the autoreset mode's checks; the first's result."""
        self._reset_ended(envs)
        restarting = self.ended if self.mode == AutoresetMode.NEXT_STEP else np.zeros(N_ENVS, dtype=bool)
        results = [env.step(action) for env in envs]
        for other in results[1:]:
            for x, y in zip(results[0][:4], other[:4], strict=True):
                np.testing.assert_array_equal(x, y)
        obs, reward, terminated, truncated, infos = results[0]
        done = terminated | truncated
        elapsed = envs[0].task.elapsed
        if self.mode == AutoresetMode.SAME_STEP:  # ended rows already started their next episode
            assert np.all(elapsed < MAX_STEPS)
            if np.any(truncated):
                assert np.all(infos["final_info"]["_is_success"] == done)
        else:  # an ended row waits at its last state (truncated exactly at 200), a restarting one reports nothing
            assert np.all(elapsed <= MAX_STEPS) and np.all(elapsed[~done] < MAX_STEPS)
            assert np.array_equal(truncated, elapsed >= MAX_STEPS)
            assert not np.any(done & restarting) and np.all(reward[restarting] == 0.0)
            assert np.all(elapsed[restarting] == 0)
            self.ended = done
        return results[0]

    @rule(data=st.data(), seed=st.one_of(st.none(), st.integers(0, 2**31)), per_env=st.booleans(),
          masked=st.booleans())
    def reset_valid(self, data: Any, seed: int | None, per_env: bool, masked: bool) -> None:
        k = self.kwargs["n_obstacles"]
        if per_env:
            options: dict[str, Any] = {"env_options": [data.draw(valid_options(k)) for _ in range(N_ENVS)]}
        else:
            options = data.draw(valid_options(k)) or {}
        if masked and self.has_reset:
            options["reset_mask"] = np.array(data.draw(st.lists(st.booleans(), min_size=N_ENVS, max_size=N_ENVS)))
        seed = seed if seed is not None or self.seeded else 0  # OS entropy would make the rules' paths flaky
        self.seeded = True
        obs, info = self.venv.reset(seed=seed, options=options)
        assert obs in self.venv.observation_space and np.all(np.isfinite(obs))
        self.has_reset = True
        self.ended = self.ended & ~options["reset_mask"] if "reset_mask" in options else np.zeros(N_ENVS, bool)

    @rule(data=st.data(), row=st.integers(0, N_ENVS - 1), masked=st.booleans())
    def reset_invalid(self, data: Any, row: int, masked: bool) -> None:
        k = self.kwargs["n_obstacles"]
        bad = data.draw(invalid_options(k))
        kind = data.draw(st.sampled_from(["row", "shared", "seed", "mask"]))
        seed: Any = None
        if kind == "row":
            env_options: list[Any] = [None] * N_ENVS
            env_options[row] = bad
            options: Any = {"env_options": env_options}
        elif kind == "shared":
            options = bad if isinstance(bad, dict) else {"env_options": bad}
        elif kind == "seed":
            seed, options = data.draw(st.one_of(bad_seeds, st.just([0] * (N_ENVS + 1)))), None
        else:
            options = {"reset_mask": data.draw(st.sampled_from([np.ones(N_ENVS + 1, bool), ["yes"] * N_ENVS]))}
        if masked and self.has_reset and kind in ("row", "shared") and isinstance(options, dict):
            options["reset_mask"] = np.zeros(N_ENVS, dtype=bool)  # D15: validated anyway
        before = snapshot(self.venv.task) if self.has_reset else None
        states = [str(g.bit_generator.state) for g in self.venv.sub_env_generators]
        with pytest.raises(ValueError):
            self.venv.reset(seed=seed, options=options)
        assert states == [str(g.bit_generator.state) for g in self.venv.sub_env_generators]
        if before is not None:
            assert_same(before, snapshot(self.venv.task))

    @precondition(lambda self: self.has_reset)
    @rule(data=st.data(), n=st.integers(1, 120))
    def run(self, data: Any, n: int) -> None:
        for action in valid_actions(data.draw, (N_ENVS, 6), n):
            obs, reward, terminated, truncated, infos = self._step([self.venv], action)
            assert obs in self.venv.observation_space and np.all(np.isfinite(obs))
            assert np.all(np.isfinite(reward))
            check_info(infos)

    @precondition(lambda self: self.has_reset)
    @rule(data=st.data())
    def step_invalid(self, data: Any) -> None:
        before = snapshot(self.venv.task)
        with pytest.raises(ValueError):
            self.venv.step(invalid_action(data.draw, (N_ENVS, 6)))
        assert_same(before, snapshot(self.venv.task))

    @precondition(lambda self: self.has_reset)
    @rule(data=st.data(), how=st.sampled_from(["deepcopy", "pickle"]), n=st.integers(1, 10))
    def copy_continues(self, data: Any, how: str, n: int) -> None:
        clone = copy.deepcopy(self.venv) if how == "deepcopy" else pickle.loads(pickle.dumps(self.venv))
        for action in valid_actions(data.draw, (N_ENVS, 6), n):
            self._step([self.venv, clone], action)  # the same results, compared there
        clone.close()

    @precondition(lambda self: self.has_reset)
    @rule()
    def render(self) -> None:
        frames = self.venv.render()
        if self.venv.render_mode == "rgb_array":
            assert len(frames) == 1 and frames[0].shape == (600, 600, 3)

    @rule()
    def close(self) -> None:
        self.venv.close_extras()

    def teardown(self) -> None:
        if self.venv is not None:
            self.venv.close()


class SB3Machine(RuleBasedStateMachine):
    """:class:`RedundantAvoidSB3VecEnv`: SB3's reset/seed/set_options/step API."""

    def __init__(self) -> None:
        super().__init__()
        self.env: Any = None

    @initialize(kwargs=env_kwargs(), seed=st.integers(0, 2**31))
    def make(self, kwargs: dict[str, Any], seed: int) -> None:
        from redundant_avoid_env.sb3 import RedundantAvoidSB3VecEnv

        self.kwargs = kwargs
        self.env = RedundantAvoidSB3VecEnv(num_envs=N_ENVS, **kwargs)
        self.env.seed(seed)
        obs = self.env.reset()
        assert obs.shape == (N_ENVS,) + self.env.observation_space.shape

    @rule(data=st.data(), seed=st.one_of(st.none(), st.integers(0, 2**31)))
    def reset_valid(self, data: Any, seed: int | None) -> None:
        self.env.seed(seed)
        self.env.set_options(data.draw(valid_options(self.kwargs["n_obstacles"])))
        obs = self.env.reset()
        assert np.all(np.isfinite(obs)) and obs in gym.vector.utils.batch_space(
            self.env.venv.single_observation_space, N_ENVS)

    @rule(data=st.data())
    def reset_invalid(self, data: Any) -> None:
        before = snapshot(self.env.venv.task)
        bad = data.draw(invalid_options(self.kwargs["n_obstacles"]))
        self.env.set_options(bad if isinstance(bad, dict) else {"bogus": bad})
        with pytest.raises(ValueError):
            self.env.reset()
        self.env.set_options(None)
        assert_same(before, snapshot(self.env.venv.task))

    @rule(data=st.data(), n=st.integers(1, 120))
    def run(self, data: Any, n: int) -> None:
        for action in valid_actions(data.draw, (N_ENVS, 6), n):
            obs, reward, done, infos = self.env.step(action)
            assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
            for i in np.flatnonzero(done):
                assert np.all(np.isfinite(infos[i]["terminal_observation"]))

    @rule(data=st.data())
    def step_invalid(self, data: Any) -> None:
        before = snapshot(self.env.venv.task)
        with pytest.raises(ValueError):
            self.env.step(invalid_action(data.draw, (N_ENVS, 6)))
        assert_same(before, snapshot(self.env.venv.task))

    @rule(data=st.data(), how=st.sampled_from(["deepcopy", "pickle"]), n=st.integers(1, 10))
    def copy_continues(self, data: Any, how: str, n: int) -> None:
        clone = copy.deepcopy(self.env) if how == "deepcopy" else pickle.loads(pickle.dumps(self.env))
        for action in valid_actions(data.draw, (N_ENVS, 6), n):
            a, b = self.env.step(action), clone.step(action)
            for x, y in zip(a[:3], b[:3], strict=True):
                np.testing.assert_array_equal(x, y)
        clone.close()

    @rule()
    def close(self) -> None:
        self.env.close()

    @invariant()
    def no_pending_action(self) -> None:
        if self.env is not None:
            assert self.env._actions is None

    def teardown(self) -> None:
        if self.env is not None:
            self.env.close()


TestSingleEnv = SingleEnvMachine.TestCase
TestSingleEnv.settings = MACHINE_SETTINGS
TestVectorEnv = VectorEnvMachine.TestCase
TestVectorEnv.settings = MACHINE_SETTINGS
TestSB3 = SB3Machine.TestCase
TestSB3.settings = MACHINE_SETTINGS
