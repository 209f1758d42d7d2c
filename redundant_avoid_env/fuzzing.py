r"""Long fuzzing runs of the env (the suite's hypothesis state machines run a few hundred short examples).

:func:`run_fuzz` cycles over every constructor option that changes the code path and drives a vector env
(:func:`fuzz_vector`, one of the three autoreset modes each) and a ``gym.make`` single env (:func:`fuzz_single`)
with random, boundary and invalid actions, seeds and reset options, copies and pickles; the checks are listed in
the README ("Fuzzing"). ``scripts/fuzz.py`` is its command line::

    report = run_fuzz(steps=100_000, seed=0)
    print("\n".join(report.lines())); assert not report.failures
"""

from __future__ import annotations

import copy
import itertools
import pickle
import time
import traceback
import warnings
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from .scenarios import ENV_SCENARIO_NAMES, get_scenario
from .vector_env import RedundantAvoidVectorEnv

__all__ = ["AUTORESET_MODES", "CONTROLLERS", "FuzzReport", "check_step", "configurations", "fuzz_single",
           "fuzz_vector", "invalid_action", "invalid_options", "random_actions", "refused", "run_fuzz",
           "valid_options"]

MAX_STEPS = 200
AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED)
CONTROLLERS = (None, {"checked_points": "every_link"}, {"avoid_task": "full"}, {"damping": 0.0},
               {"damping": 1e-3}, {"damping": 1e3}, {"priority": "ee_first"}, {"ee_in_null_space": "optimal"},
               {"lambda_mode": "constant", "avoid_speed_mode": "constant", "unilateral": False})


def configurations() -> list[dict[str, Any]]:
    """Every combination of the constructor options that change the code path (obstacle-free: ``random`` only)."""
    out = []
    for scenario, mode, k, gate, features, terminate in itertools.product(
        ENV_SCENARIO_NAMES, ("joint_velocity", "residual"), (0, 1, 3, 8), ("none", "lambda", "look_ahead"),
        (False, True), (False, True),
    ):
        if k == 0 and get_scenario(scenario).min_obstacles > 0:
            continue
        out.append({"scenario": scenario, "action_mode": mode, "n_obstacles": k, "residual_gate": gate,
                    "link_features": features, "terminate_on_collision": terminate})
    return out


def random_actions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Valid actions: uniform in range, at the bounds, zero, or far outside (clipped by the env)."""
    kind = rng.choice(4, p=[0.6, 0.15, 0.15, 0.1])
    if kind == 0:
        return rng.uniform(-1, 1, shape).astype(np.float32)
    if kind == 1:
        return rng.choice([-1.0, 1.0], size=shape)
    if kind == 2:
        return np.zeros(shape, np.float32)
    return rng.uniform(-1e6, 1e6, shape)


def invalid_action(rng: np.random.Generator, shape: tuple[int, ...]) -> Any:
    """An action the env must refuse: NaN, infinite, the wrong shape, None, strings, bools, complex."""
    bad = np.zeros(shape)
    choice = rng.integers(7)
    if choice == 0:
        bad.flat[rng.integers(bad.size)] = np.nan
    elif choice == 1:
        bad.flat[rng.integers(bad.size)] = -np.inf
    elif choice == 2:
        return np.zeros(shape[:-1] + (shape[-1] - 1,))
    elif choice == 3:
        return None
    elif choice == 4:
        return np.full(shape, "0.1")
    elif choice == 5:
        return np.ones(shape, bool)
    else:
        return bad + 1j
    return bad


def valid_options(rng: np.random.Generator, k: int) -> dict[str, Any]:
    """Random valid ``reset`` options for an env of ``k`` obstacles."""
    options: dict[str, Any] = {}
    if rng.random() < 0.3:
        # e.g. crowded (level 2) needs 3 slots: with fewer, the env refuses it (an invalid option)
        names = [n for n in ENV_SCENARIO_NAMES if get_scenario(n).min_obstacles <= k]
        options["scenario"] = str(rng.choice(names))
    if rng.random() < 0.3:
        options["q0"] = rng.uniform(-10, 10, 6)
    if rng.random() < 0.3:
        options["goal"] = rng.uniform(-12, 12, 2)
    if rng.random() < 0.3:
        m = int(rng.integers(0, k + 1))
        options["centers"] = rng.uniform(-10, 10, (m, 2))
        if rng.random() < 0.5:
            options["velocities"] = rng.uniform(-1, 1, (m, 2))
        if rng.random() < 0.5:
            options["radii"] = rng.uniform(0.05, 1.0, m)
    return options


def invalid_options(rng: np.random.Generator, k: int) -> Any:
    """``reset`` options the env must refuse (for an env of ``k`` obstacles)."""
    return [
        {"bogus": 1}, {"scenario": "nowhere"}, {"q0": [np.nan] * 6}, {"q0": [True] + [0.0] * 5}, {"q0": ["0"] * 6},
        {"q0": [0.0] * 5}, {"goal": [100.0, 0.0]}, {"goal": [1j, 0]}, {"centers": [[0.0, 5.0]] * (k + 1)},
        {"centers": [[100.0, 0.0]], "velocities": [[0.5, 0.0]]} if k else {"radii": [1.0]},
        {"centers": [[0.0, 5.0]], "radii": [50.0]} if k else {"velocities": [[0.1, 0.0]]}, ["q0"],
    ][int(rng.integers(12))]


def _state(task: Any) -> list[np.ndarray]:
    return [np.copy(getattr(task, n)) for n in ("q", "centers", "velocities", "radii", "elapsed", "path_length")]


def _same(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def refused(call: Any, error: type[Exception], counts: Counter, key: str, accepted: str) -> None:
    """``call()`` must raise ``error`` (counted as ``key``); ``AssertionError(accepted)`` if it does not."""
    try:
        call()
    except error:
        counts[key] += 1
        return
    raise AssertionError(accepted)


def check_step(space: gym.Space, obs: np.ndarray, reward: Any, info: dict[str, Any], counts: Counter) -> None:
    """``AssertionError`` unless the step's observation is finite and in ``space`` and its reward and infos finite."""
    assert np.all(np.isfinite(obs)), "non-finite observation"
    assert obs in space, "observation outside the observation space"
    assert np.all(np.isfinite(reward)), "non-finite reward"
    for key, value in info.items():
        if key.startswith("_") or key in ("final_info", "final_obs"):
            continue
        array = np.asarray(value, dtype=np.float64)
        if "min_clearance" in key:
            assert not np.any(np.isnan(array)), key
            counts["inf_min_clearance"] += int(np.sum(np.isinf(array)))
        else:
            assert np.all(np.isfinite(array)), f"non-finite info[{key!r}]"


def fuzz_vector(kwargs: dict[str, Any], rng: np.random.Generator, n_envs: int, budget: int, counts: Counter,
                mode: AutoresetMode = AutoresetMode.NEXT_STEP) -> None:
    """Drive a vector env of ``n_envs`` under ``kwargs`` for ``budget`` env steps, checking every call."""
    venv = RedundantAvoidVectorEnv(num_envs=n_envs, autoreset_mode=mode, **kwargs)
    venv.reset(seed=int(rng.integers(2**31)))
    counts["resets_accepted"] += 1
    counts[f"autoreset_{mode.name.lower()}"] += 1
    k, shape = kwargs["n_obstacles"], (n_envs, 6)
    # Rows whose episode ended in the last step: NEXT_STEP restarts them in the next step, DISABLED needs a reset.
    ended = np.zeros(n_envs, dtype=bool)

    def reset_ended(envs: list[RedundantAvoidVectorEnv]) -> None:
        """DISABLED: stepping an ended row is refused (and changes nothing); then the ended rows are reset."""
        if mode != AutoresetMode.DISABLED or not np.any(ended):
            return
        before = _state(envs[0].task)
        refused(lambda: envs[0].step(np.zeros(shape)), gym.error.ResetNeeded, counts, "reset_needed_raised",
                "DISABLED: an ended row was stepped")
        assert _same(before, _state(envs[0].task)), "a refused step changed an episode"
        first = [env.reset(options={"reset_mask": ended.copy()})[0] for env in envs]
        assert all(np.array_equal(first[0], o) for o in first), "copy diverged at a masked reset"
        ended[:] = False
        counts["masked_resets"] += 1

    steps = 0
    while steps < budget:
        event = rng.random()
        if event < 0.02:
            before, gens = _state(venv.task), [str(g.bit_generator.state) for g in venv.sub_env_generators]
            rows = [None] * n_envs
            rows[int(rng.integers(n_envs))] = invalid_options(rng, k)
            options = {"env_options": rows}
            if rng.random() < 0.5:
                options["reset_mask"] = np.zeros(n_envs, bool)
            refused(lambda options=options: venv.reset(options=options), ValueError, counts, "resets_rejected",
                    f"invalid reset options accepted: {options}")
            assert _same(before, _state(venv.task)), "a rejected reset changed an episode"
            assert gens == [str(g.bit_generator.state) for g in venv.sub_env_generators], "rejected reset drew"
        elif event < 0.04:
            mask = rng.random(n_envs) < 0.5
            obs, _ = venv.reset(options={"env_options": [valid_options(rng, k) for _ in range(n_envs)],
                                         "reset_mask": mask})
            ended &= ~mask
            check_step(venv.observation_space, obs, 0.0, {}, counts)
            counts["resets_accepted"] += 1
        elif event < 0.06:
            before = _state(venv.task)
            refused(lambda: venv.step(invalid_action(rng, shape)), ValueError, counts, "invalid_actions_rejected",
                    "invalid action accepted")
            assert _same(before, _state(venv.task)), "a rejected step changed an episode"
        elif event < 0.065:
            clone = copy.deepcopy(venv) if rng.random() < 0.5 else pickle.loads(pickle.dumps(venv))
            for _ in range(5):
                reset_ended([venv, clone])
                action = random_actions(rng, shape)
                a, b = venv.step(action), clone.step(action)
                assert all(np.array_equal(x, y) for x, y in zip(a[:4], b[:4], strict=True)), "copy diverged"
                if mode != AutoresetMode.SAME_STEP:
                    ended = a[2] | a[3]
                steps += n_envs
            counts["copies_checked"] += 1
        else:
            reset_ended([venv])
            centers, speed = venv.task.centers.copy(), np.linalg.norm(venv.task.velocities, axis=-1)
            restarting = ended.copy() if mode == AutoresetMode.NEXT_STEP else np.zeros(n_envs, dtype=bool)
            obs, reward, terminated, truncated, info = venv.step(random_actions(rng, shape))
            steps += n_envs
            check_step(venv.observation_space, obs, reward, info, counts)
            done = terminated | truncated
            assert not np.any(done & restarting), "a restarting row reported the end of an episode"
            # Rows that start a new episode in this step: SAME_STEP the ended ones, NEXT_STEP those that ended
            # in the last step (their action ignored, reward 0).
            started = done if mode == AutoresetMode.SAME_STEP else restarting
            assert np.all(reward[restarting] == 0.0), "a restarting row got a reward"
            # Continuous motion: a wall reflection moves an obstacle by at most its speed, the base keep-out
            # projection by at most its speed plus the keep-out radius; a jump across the box is a bug (D8).
            jump = np.linalg.norm(venv.task.centers - centers, axis=-1) - speed - venv.task.keepout
            assert np.all(jump[~started] <= 1e-9), f"obstacle jumped {jump[~started].max():.3g} beyond its step"
            # The time limit: truncated at 200 exactly (NEXT_STEP, DISABLED: the ended row waits at 200).
            elapsed = venv.task.elapsed
            assert np.all(elapsed <= MAX_STEPS) and np.all(elapsed[~done | started] < MAX_STEPS), \
                "episode longer than the time limit"
            assert np.array_equal(truncated & ~started, (elapsed >= MAX_STEPS) & ~started), "truncation off 200"
            if mode != AutoresetMode.SAME_STEP:
                ended = done
            counts["episodes_ended"] += int(done.sum())
            counts["truncations"] += int(truncated.sum())
    counts["vector_steps"] += steps
    venv.close()


def fuzz_single(kwargs: dict[str, Any], rng: np.random.Generator, counts: Counter) -> None:
    """One episode of a ``gym.make`` env under ``kwargs``: invalid and valid resets, a copy, invalid seeds."""
    env = gym.make("RedundantAvoid-v0", **kwargs)
    k = kwargs["n_obstacles"]
    refused(lambda: env.reset(options=invalid_options(rng, k)), ValueError, counts, "resets_rejected",
            "invalid first reset accepted")
    env.reset(seed=int(rng.integers(2**31)), options=valid_options(rng, k))
    counts["resets_accepted"] += 1
    for step in range(1, MAX_STEPS + 1):
        obs, reward, terminated, truncated, info = env.step(random_actions(rng, (6,)))
        counts["single_steps"] += 1
        check_step(env.observation_space, obs, reward, info, counts)
        assert truncated == (step == MAX_STEPS and not terminated), f"truncated={truncated} at step {step}"
        if step == 50:
            clone = pickle.loads(pickle.dumps(env)) if rng.random() < 0.5 else copy.deepcopy(env)
            action = random_actions(rng, (6,))
            assert np.array_equal(env.step(action)[0], clone.step(action)[0]), "single-env copy diverged"
            counts["copies_checked"] += 1
            counts["single_steps"] += 1
            break
    bad_seed = [-1, "0", 1.5, True][int(rng.integers(4))]
    refused(lambda: env.reset(seed=bad_seed), ValueError, counts, "resets_rejected", f"seed {bad_seed!r} accepted")
    refused(lambda: env.step(np.zeros(6, np.float32)), gym.error.ResetNeeded, counts, "reset_needed_raised",
            "step after a rejected reset accepted")
    env.close()


@dataclass
class FuzzReport:
    """What :func:`run_fuzz` did: its counts, the failed checks (each with its configuration) and its wall time."""

    seed: int
    configurations: int  # fuzzed
    option_sets: int  # of :func:`configurations`, each run with one of :data:`CONTROLLERS`
    seconds: float
    counts: Counter = field(default_factory=Counter)
    failures: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """The printed report: a summary line, one line per count, the failures (the first ten)."""
        out = [f"fuzz: seed {self.seed}, {self.configurations} configurations (of {self.option_sets} x "
               f"{len(CONTROLLERS)} controllers) in {self.seconds:.0f} s"]
        out += [f"  {key:26s} {self.counts[key]:>10d}" for key in sorted(self.counts)]
        out.append(f"  {'failures':26s} {len(self.failures):>10d}")
        return out + self.failures[:10]


def run_fuzz(steps: int = 1_000_000, seed: int = 0, num_envs: int = 16, steps_per_config: int = 3200
             ) -> FuzzReport:
    """Fuzz random configurations until ``steps`` env steps (vector rows + single) have run; every failed check is
    recorded with its configuration and the run goes on."""
    warnings.filterwarnings("ignore")
    rng = np.random.default_rng(seed)
    configs = configurations()
    counts: Counter = Counter()
    failures: list[str] = []
    start = time.perf_counter()
    for index in itertools.count():
        if counts["vector_steps"] + counts["single_steps"] >= steps:
            break
        kwargs = dict(configs[int(rng.integers(len(configs)))])
        kwargs["controller"] = CONTROLLERS[index % len(CONTROLLERS)]
        mode = AUTORESET_MODES[int(rng.integers(len(AUTORESET_MODES)))]
        try:
            fuzz_vector(kwargs, rng, num_envs, steps_per_config, counts, mode)
            fuzz_single(kwargs, rng, counts)
        except Exception:  # every failed check is recorded with its configuration; the run goes on
            failures.append(f"{kwargs}, autoreset {mode.name}: {traceback.format_exc(limit=3)}")
        counts["configurations"] += 1
    return FuzzReport(seed, counts["configurations"], len(configs), time.perf_counter() - start,
                      counts, failures)
