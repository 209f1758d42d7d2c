"""How the env meets Gymnasium's ecosystem: the registry (pprint heading, reward_threshold), the ``module:id`` form
that subprocess workers need, and the warning when human rendering has no screen."""

from __future__ import annotations

import functools
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

OURS = [spec for spec in gym.registry.values()
        if isinstance(spec.entry_point, str) and spec.entry_point.startswith("redundant_avoid_env.")]
MODULE_ID = "redundant_avoid_env:RedundantAvoid-v0"


def _groups() -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    heading = None
    for line in gym.pprint_registry(disable_print=True).splitlines():
        if line.startswith("=====") and line.endswith("====="):
            heading = line.strip("= ")
            groups[heading] = []
        elif heading is not None:
            groups[heading].extend(line.split())
    return groups


def test_pprint_registry_lists_our_envs_under_the_package_name() -> None:
    groups = _groups()
    assert "RedundantAvoid-v0" in groups.get("redundant_avoid_env", []), groups.keys()
    assert "env" not in groups  # the heading gymnasium guessed from "redundant_avoid_env.env:..."
    assert {spec.id for spec in OURS} <= set(groups["redundant_avoid_env"])


def test_the_plain_and_module_ids_still_work() -> None:
    for env_id in ("RedundantAvoid-v0", MODULE_ID):
        env = gym.make(env_id)
        assert env.spec is not None and env.spec.id == "RedundantAvoid-v0"
        env.reset(seed=0)
        env.close()
    assert gym.spec("RedundantAvoid-v0").max_episode_steps == 200
    venv = gym.make_vec("RedundantAvoid-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, RedundantAvoidVectorEnv)
    venv.close()


@pytest.mark.parametrize("spec", OURS, ids=lambda s: s.id)
def test_every_registered_env_has_a_reward_threshold(spec) -> None:
    assert spec.reward_threshold is not None and np.isfinite(spec.reward_threshold)


def _mean_return(action_mode: str, policy, episodes_per_env: int, n_envs: int = 100, seed: int = 2024) -> float:
    venv = RedundantAvoidVectorEnv(num_envs=n_envs, action_mode=action_mode)
    obs, _ = venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    running = np.zeros(n_envs)
    returns: list[list[float]] = [[] for _ in range(n_envs)]
    while min(len(r) for r in returns) < episodes_per_env:
        obs, reward, terminated, truncated, _ = venv.step(policy(obs, rng))
        running += reward
        for i in np.flatnonzero(terminated | truncated):
            returns[i].append(running[i])
            running[i] = 0.0
    venv.close()
    return float(np.mean([r[:episodes_per_env] for r in returns]))


def test_reward_threshold_is_the_baseline_mean_return() -> None:
    # Measured on 10 000 episodes (seed 123): 18.23 (std 4.0 per episode). Here 300 other episodes: s.e. ~0.25.
    threshold = gym.spec("RedundantAvoid-v0").reward_threshold
    baseline = _mean_return("residual", lambda obs, rng: np.zeros((obs.shape[0], 6), np.float32), 3)
    assert abs(baseline - threshold) < 1.0, baseline
    random = _mean_return("joint_velocity",
                          lambda obs, rng: rng.uniform(-1, 1, (obs.shape[0], 6)).astype(np.float32), 1)
    assert random < threshold - 10.0, random


def test_plain_id_needs_the_import_module_id_does_not() -> None:
    # What a subprocess worker sees: a fresh interpreter that never imported the package.
    code = "import gymnasium as gym; gym.make({!r}).reset(seed=0); print('ok')"
    plain = subprocess.run([sys.executable, "-c", code.format("RedundantAvoid-v0")], capture_output=True, text=True)
    assert plain.returncode != 0 and "NameNotFound" in plain.stderr
    module = subprocess.run([sys.executable, "-c", code.format(MODULE_ID)], capture_output=True, text=True)
    assert module.returncode == 0 and module.stdout.strip() == "ok", module.stderr[-2000:]


def test_sb3_subproc_vec_env_with_module_id() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # functools.partial(gym.make, ...) pickles by reference to gymnasium only: the spawned workers import nothing else.
    venv = SubprocVecEnv([functools.partial(gym.make, MODULE_ID, action_mode="residual")] * 2, start_method="spawn")
    try:
        venv.seed(0)
        obs = venv.reset()
        obs2, reward, done, info = venv.step(np.zeros((2, 6), np.float32))
        assert obs.shape == obs2.shape == (2, venv.observation_space.shape[0])
        assert np.all(np.isfinite(reward)) and "is_success" in info[0]
    finally:
        venv.close()


def test_gymnasium_async_vector_env_with_module_id() -> None:
    venv = gym.vector.AsyncVectorEnv([functools.partial(gym.make, MODULE_ID)] * 2, context="spawn")
    try:
        obs, _ = venv.reset(seed=0)
        obs2, reward, terminated, truncated, info = venv.step(np.zeros((2, 6), np.float32))
        assert obs.shape == obs2.shape and np.all(np.isfinite(reward)) and "is_success" in info
        # Same seeds, same episodes as in this process.
        single = gym.make(MODULE_ID)
        first, _ = single.reset(seed=1)
        np.testing.assert_array_equal(obs[1], first)
    finally:
        venv.close()


HUMAN = r"""
import warnings
warnings.simplefilter("always")
import gymnasium as gym
import numpy as np
import redundant_avoid_env
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    for _ in range(2):
        env = gym.make("RedundantAvoid-v0", render_mode="human")
        env.reset(seed=0)
        env.step(np.zeros(6, np.float32))
        env.render()
        env.close()
print(sum("no display" in str(w.message) for w in caught))
"""


@pytest.mark.parametrize(("sdl_driver", "expected"), [(None, "1"), ("dummy", "0")])
def test_human_mode_warns_once_when_sdl_falls_back_to_no_screen(sdl_driver: str | None, expected: str) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    if sdl_driver is not None:
        env["SDL_VIDEODRIVER"] = sdl_driver  # asked for explicitly: no warning
    proc = subprocess.run([sys.executable, "-c", HUMAN], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == expected, proc.stdout + proc.stderr[-2000:]


def test_registration_constants() -> None:
    assert redundant_avoid_env.REGISTRY_HEADING == "redundant_avoid_env"
    assert gym.spec("RedundantAvoid-v0").reward_threshold == redundant_avoid_env.REWARD_THRESHOLD
