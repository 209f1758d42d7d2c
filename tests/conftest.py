"""Fixtures shared by the test files: the arm, env factories (closed after the test) and episode runners."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env  # noqa: F401  (registers RedundantAvoid-v0)
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

ENV_ID = "RedundantAvoid-v0"


@pytest.fixture(scope="session")
def arm() -> PlanarArm:
    """The env's default arm (six links of 2.0)."""
    return PlanarArm()


@pytest.fixture
def make_env() -> Iterator[Callable[..., gym.Env]]:
    """``make_env(**kwargs)``: ``gym.make("RedundantAvoid-v0", **kwargs)``, closed after the test."""
    made: list[gym.Env] = []

    def make(**kwargs: Any) -> gym.Env:
        env = gym.make(ENV_ID, **kwargs)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()


@pytest.fixture
def make_vector_env() -> Iterator[Callable[..., RedundantAvoidVectorEnv]]:
    """``make_vector_env(num_envs, **kwargs)``: a :class:`RedundantAvoidVectorEnv`, closed after the test."""
    made: list[RedundantAvoidVectorEnv] = []

    def make(num_envs: int = 2, **kwargs: Any) -> RedundantAvoidVectorEnv:
        venv = RedundantAvoidVectorEnv(num_envs=num_envs, **kwargs)
        made.append(venv)
        return venv

    yield make
    for venv in made:
        venv.close()


def random_actions(n_joints: int, steps: int = 200) -> np.ndarray:
    """A fixed sequence of uniform actions in [-1, 1], long enough for a whole episode."""
    return np.random.default_rng(20240613).uniform(-1.0, 1.0, size=(steps, n_joints)).astype(np.float32)


def _run_episode(env: gym.Env, seed: int | None, actions: np.ndarray | None = None, options: dict | None = None,
                 render: bool = False) -> list[tuple]:
    """``[(obs, info), (obs, reward, terminated, truncated, info), ...]`` until the episode ends or the actions
    (default: :func:`random_actions` for the env's arm) run out."""
    if actions is None:
        actions = random_actions(env.action_space.shape[0])
    obs, info = env.reset(seed=seed, options=options)
    transitions: list[tuple] = [(obs, info)]
    for action in actions:
        out = env.step(action)
        if render:
            env.render()
        transitions.append(out)
        if out[2] or out[3]:
            break
    return transitions


def _run_policy_episode(env: gym.Env, policy: Callable[[np.ndarray], np.ndarray], seed: int | None,
                        on_step: Callable[[np.ndarray, dict], None] | None = None) -> dict:
    """One episode of ``policy`` (``policy(obs) -> action`` for one observation); ``on_step(action, info)``
    after every step; returns the last step's info."""
    obs, _ = env.reset(seed=seed)
    while True:
        action = policy(obs)
        obs, _, terminated, truncated, info = env.step(action)
        if on_step is not None:
            on_step(action, info)
        if terminated or truncated:
            return info


def _roll_vector_env(venv: gym.vector.VectorEnv, actions: np.ndarray, seed: int | None) -> list[tuple]:
    """``[(obs, info), (obs, reward, terminated, truncated, info), ...]`` of ``venv.reset(seed=seed)`` and a step
    per action (arrays copied). With ``autoreset_mode`` DISABLED the finished sub-envs are reset
    (``reset_mask``) after each step, and ``(mask, that reset's observation)`` ends the step's tuple."""
    disabled = venv.metadata.get("autoreset_mode") == gym.vector.AutoresetMode.DISABLED
    records: list[tuple] = [venv.reset(seed=seed)]
    for action in actions:
        obs, reward, terminated, truncated, info = venv.step(action)
        record = [obs.copy(), np.array(reward), np.array(terminated), np.array(truncated), info]
        done = terminated | truncated
        if disabled and np.any(done):
            reset_obs, _ = venv.reset(options={"reset_mask": done})
            record.append((done, reset_obs.copy()))
        records.append(tuple(record))
    return records


@pytest.fixture(scope="session")
def run_episode() -> Callable[..., list[tuple]]:
    """``run_episode(env, seed, actions=None, options=None, render=False)``: the transitions of one episode."""
    return _run_episode


@pytest.fixture(scope="session")
def run_policy_episode() -> Callable[..., dict]:
    """``run_policy_episode(env, policy, seed, on_step=None)``: the last info of one episode under ``policy``."""
    return _run_policy_episode


@pytest.fixture(scope="session")
def roll_vector_env() -> Callable[..., list[tuple]]:
    """``roll_vector_env(venv, actions (T, N, n), seed)``: the reset and the ``T`` step results."""
    return _roll_vector_env
