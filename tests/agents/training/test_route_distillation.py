"""The planner's route as a function of the state, its labels across processes, and the distilled network's fit."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policies.route import ROUTE_ENV_KWARGS, RouteLabeler, RouteSettings, route_policy
from agents.training.route_distillation import RouteData, collect_route_labels, fit_route_network, load_route_data
from redundant_avoid_env import LEVELS
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

LEVEL1 = "RedundantAvoidLevel1-v0"


def _level1_env(n_envs: int = 2) -> RedundantAvoidVectorEnv:
    return RedundantAvoidVectorEnv(num_envs=n_envs, **{**LEVELS[LEVEL1].kwargs, **ROUTE_ENV_KWARGS})


def test_route_label_is_a_function_of_the_state() -> None:
    venv = _level1_env(2)
    obs, _ = venv.reset(seed=7)
    layout = venv.observation_layout
    first, planned = RouteLabeler(layout)(obs)
    again, _ = RouteLabeler(layout)(obs)  # a fresh labeler: no memory, fixed seed
    labeler = RouteLabeler(layout)
    labeler(obs[::-1])  # what it saw before must not change its answer
    third, _ = labeler(obs)
    venv.close()
    assert planned.all()
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, third)
    assert np.all(np.abs(first) <= 1.0 + 1e-6) and np.all(np.max(np.abs(first), axis=1) > 0.05)


def test_route_label_without_a_plan_is_the_controller_command() -> None:
    venv = _level1_env(1)
    obs, _ = venv.reset(seed=3)
    layout = venv.observation_layout
    venv.close()

    class NoPlan(RouteLabeler):
        def plan_row(self, *args: object) -> object:
            class Plan:
                collision_free = False
            return Plan()

    labels, planned = NoPlan(layout)(obs)
    assert not planned.any()
    np.testing.assert_allclose(labels, layout.controller_command(obs), atol=1e-6)


@pytest.mark.parametrize("kwargs", [{"lookahead": 0}, {"lookahead": 1.5}, {"gain": 0.0}, {"gain": float("nan")}])
def test_route_settings_reject_bad_values(kwargs: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        RouteSettings(**kwargs)


def test_route_policy_executes_the_chooser_through_the_shield() -> None:
    venv = _level1_env(3)
    obs, _ = venv.reset(seed=11)
    n = venv.observation_layout.n_joints
    policy = route_policy(venv, lambda o: np.zeros((o.shape[0], n), np.float32), RouteSettings(gain=2.0))
    action = policy(obs)
    command = venv.observation_layout.controller_command(obs)
    venv.close()
    assert action.shape == (3, n) and policy.config.inner_output == "command"
    # The proposal is standing still: the residual that cancels the controller's command, unless the shield
    # replaced it (standing still is safe at the start, which is clear of the obstacle).
    np.testing.assert_allclose(action, np.clip(-command / 2.0, -1, 1), atol=1e-6)


def test_collect_and_fit(tmp_path) -> None:
    summary = collect_route_labels(tmp_path, LEVEL1, seed=5, workers=1, n_envs=2, max_states=4, save_every=1)
    data = load_route_data([tmp_path / "worker0.npz"])
    assert summary[0]["states"] == len(data) == 4
    venv = _level1_env(1)
    width = venv.observation_layout.size
    venv.close()
    assert data.observations.shape == (4, width)
    assert np.all(np.abs(data.labels) <= 1.0 + 1e-6) and data.planner_acted.all()
    with pytest.raises(ValueError, match="label_every"):
        collect_route_labels(tmp_path, LEVEL1, workers=1, label_every=0)


def test_fit_route_network_learns_a_smooth_map() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2000, 8)).astype(np.float32)
    y = np.tanh(x[:, :3] @ rng.normal(size=(3, 2))).astype(np.float32)
    data = RouteData(x, y, np.ones(2000, bool), np.ones(2000, bool), np.zeros(0, bool), np.zeros(0, bool))
    policy, stats = fit_route_network(data, hidden=(32, 32), epochs=30)
    assert stats["train_mse"] < 0.1 * stats["label_var"]
    np.testing.assert_allclose(policy(x[:50]), np.clip(policy(x[:50]), -1, 1))
    assert float(np.mean((policy(x) - y) ** 2)) == pytest.approx(stats["train_mse"], rel=1e-3, abs=1e-6)
