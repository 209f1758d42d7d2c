"""The hand-written one-step safety filter (:mod:`agents.policies.look_ahead_filter`): its first-order guarantee, the
degenerate inputs, input validation, and that it removes collisions the controller alone has."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from oracle.task import task_link_features

from agents.evaluation.harness import run_episodes
from agents.policies.look_ahead_filter import ENV_KWARGS, LookAheadFilterPolicy, look_ahead_correction
from agents.policies.registry import resolve_policy

N = 6


def features_with(gradients: np.ndarray, ahead: np.ndarray) -> np.ndarray:
    batch = gradients.shape[0]
    out = np.zeros((batch, N, N + 2))
    out[..., :N] = gradients
    out[..., N + 1] = ahead
    return out


def test_one_short_link_is_closed_to_first_order_with_the_smallest_change() -> None:
    rng = np.random.default_rng(0)
    gradients = np.tril(rng.normal(size=(50, N, N)))
    ahead = np.full((50, N), 2.0)
    ahead[:, 3] = rng.uniform(-0.5, 0.3, 50)  # only link 3 falls short of the 0.4 margin
    change = look_ahead_correction(features_with(gradients, ahead), margin=0.4)
    np.testing.assert_allclose(np.einsum("bj,bj->b", gradients[:, 3], change), 0.4 - ahead[:, 3], atol=1e-12)
    # Minimum norm: the change is along the link's gradient.
    cosine = np.einsum("bj,bj->b", gradients[:, 3], change) / (
        np.linalg.norm(gradients[:, 3], axis=1) * np.linalg.norm(change, axis=1))
    np.testing.assert_allclose(cosine, 1.0, atol=1e-12)


def test_no_shortfall_or_no_lever_gives_no_change() -> None:
    gradients = np.ones((2, N, N))
    assert np.all(look_ahead_correction(features_with(gradients, np.full((2, N), 0.5)), margin=0.4) == 0.0)
    stuck = look_ahead_correction(features_with(np.zeros((2, N, N)), np.full((2, N), -1.0)), margin=0.4)
    assert np.all(stuck == 0.0)


def test_bad_inputs_are_named() -> None:
    with pytest.raises(ValueError, match="link_features must have shape"):
        look_ahead_correction(np.zeros((2, N, N)))
    with pytest.raises(ValueError, match="margin must be a finite number > 0"):
        LookAheadFilterPolicy(margin=0.0)
    with pytest.raises(ValueError, match="residual_scale must be a finite number > 0"):
        LookAheadFilterPolicy(residual_scale=float("nan"))
    with pytest.raises(ValueError, match="observations must have shape"):
        LookAheadFilterPolicy()(np.zeros((3, 10), np.float32))


def test_filter_removes_collisions_of_the_controller() -> None:
    """Fast obstacles (0.3-0.6 per step), the same 2000 episodes: the controller alone collides in a few dozen
    of them, the filter in clearly fewer, without losing arrivals."""
    episode = {"scenario": "random", "obstacle_speed_range": (0.3, 0.6)}
    baseline = resolve_policy("baseline")
    filtered = resolve_policy("look_ahead_filter")
    assert filtered.env_kwargs == ENV_KWARGS
    base = run_episodes(baseline.predict, 2000, seed=4, env_kwargs={**baseline.env_kwargs, **episode}).results
    ours = run_episodes(filtered.predict, 2000, seed=4, env_kwargs={**filtered.env_kwargs, **episode}).results
    assert base.collided.sum() >= 15
    assert ours.collided.sum() <= 0.6 * base.collided.sum()
    assert ours.success.sum() >= base.success.sum()


@pytest.mark.parametrize("link_lengths", [(3.0,) * 4, (1.5,) * 8])
def test_filter_reads_the_layout_of_other_arms(make_env: Any, link_lengths: tuple) -> None:
    env = make_env(link_lengths=link_lengths, n_obstacles=6, obstacle_speed_range=(0.3, 0.6), residual_scale=0.4,
                   **ENV_KWARGS)
    policy = LookAheadFilterPolicy(env)
    n = len(link_lengths)
    assert policy.n_joints == n and policy.residual_scale == 0.4
    obs, _ = env.reset(seed=0)
    layout = env.unwrapped.observation_layout
    corrected = 0
    for _ in range(1000):
        action = policy(obs[None])[0]
        assert action.shape == (n,)
        expected = look_ahead_correction(task_link_features(env.unwrapped.task)) / 0.4
        np.testing.assert_allclose(action, np.clip(expected[0], -1, 1), atol=1e-5)
        corrected += bool(np.any(action != 0))
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
        if corrected >= 5:
            break
    assert corrected >= 5  # the filter acted (its numbers are checked against the features above)
    np.testing.assert_array_equal(layout.link_feature_blocks(obs).shape, (n, n + 2))
    with pytest.raises(ValueError, match="link features"):
        LookAheadFilterPolicy(make_env(link_lengths=link_lengths))
    with pytest.raises(ValueError, match="observations must have shape"):
        LookAheadFilterPolicy()(obs[None])  # the default arm's layout: another size
