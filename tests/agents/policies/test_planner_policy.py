"""Tests of the ``planner`` policy (``agents.policies.planner``) in the env and the evaluation harness."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env  # noqa: F401  (registers the env)
from agents.evaluation.harness import run_episodes
from agents.policies.planner import ENV_KWARGS, PlannerPolicy, make_planner_policy
from agents.policies.registry import resolve_policy
from redundant_avoid_env.scenarios import REPORT_FRAMES


def _run_named(name: str, policy: PlannerPolicy, kwargs: dict, frames: int = REPORT_FRAMES):
    env = gym.make("RedundantAvoid-v0", scenario=name, **kwargs)
    obs, _ = env.reset(seed=0)
    min_clearance, steps = np.inf, None
    for t in range(1, frames + 1):
        action = policy(obs[None])[0]
        assert np.all(np.abs(action) <= 1.0)
        obs, _, terminated, _, info = env.step(action)
        min_clearance = min(min_clearance, info["min_clearance"])
        if terminated:
            steps = t
            break
    env.close()
    return info, min_clearance, steps


@pytest.mark.parametrize("name", ["failure", "on_path"])
def test_planner_reaches_the_report_scenarios_without_collision_within_100_frames(name):
    policy, kwargs = make_planner_policy(seed=0)
    info, min_clearance, steps = _run_named(name, policy, kwargs)
    assert steps is not None and steps <= REPORT_FRAMES
    assert info["is_success"] and not info["collided"] and min_clearance > 0


def test_the_controller_alone_stalls_on_failure():
    # The reason the planner exists: the same episode under the zero residual (the controller) does not arrive.
    env = gym.make("RedundantAvoid-v0", scenario="failure", **ENV_KWARGS)
    env.reset(seed=0)
    for _ in range(REPORT_FRAMES):
        _, _, terminated, _, info = env.step(np.zeros(6, dtype=np.float32))
        assert not terminated
    env.close()


def test_planner_beats_the_baseline_on_seeded_trap_episodes():
    policy, kwargs = make_planner_policy(seed=0)
    planner = run_episodes(policy, 12, seed=77, env_kwargs={**kwargs, "scenario": "trap"}, n_envs=6).results
    baseline = resolve_policy("baseline")
    base = run_episodes(baseline.predict, 12, seed=77, env_kwargs={**baseline.env_kwargs, "scenario": "trap"},
                        n_envs=6).results
    assert planner.success.sum() >= 11 and not planner.collided.any()
    assert planner.success.sum() > base.success.sum()
    assert policy.plans_made >= 12  # one plan per episode at least: episode starts are detected


def test_planner_on_moving_trap_with_periodic_replanning():
    policy, kwargs = make_planner_policy(seed=0, replan_every=10)
    run = run_episodes(policy, 4, seed=5, env_kwargs={**kwargs, "scenario": "trap_moving"}, n_envs=2)
    assert run.results.success.sum() >= 3 and not run.results.collided.any()
    assert policy.plans_made > 4


def test_same_seed_same_actions():
    actions = []
    for _ in range(2):
        policy, kwargs = make_planner_policy(seed=3)
        env = gym.make("RedundantAvoid-v0", scenario="trap", **kwargs)
        obs, _ = env.reset(seed=21)
        run = []
        for _ in range(20):
            action = policy(obs[None])[0]
            run.append(action)
            obs, *_ = env.step(action)
        env.close()
        actions.append(np.array(run))
    np.testing.assert_array_equal(actions[0], actions[1])


def test_bad_options_and_observations_raise_value_error():
    with pytest.raises(ValueError, match="unknown planner options"):
        make_planner_policy(horizon=3)
    with pytest.raises(ValueError, match="replan_every"):
        make_planner_policy(replan_every=-1)
    policy, _ = make_planner_policy()
    with pytest.raises(ValueError, match="observations"):
        policy(np.zeros((1, 7), dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        policy(np.full((1, 36), np.nan, dtype=np.float32))


def test_episode_instances_are_the_harness_episodes():
    from agents.policies.planner import episode_instances
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    instances = episode_instances(6, seed=40, env_kwargs={"scenario": "trap"}, n_envs=3)
    venv = RedundantAvoidVectorEnv(num_envs=3, scenario="trap")
    venv.reset(seed=40)
    for i in range(3):  # sub-env i's first episode is result i * 2 (quota 2 each)
        np.testing.assert_allclose(venv.task.centers[i][venv.task.active[i]], instances[2 * i].centers)
        np.testing.assert_allclose(venv.task.goal[i], instances[2 * i].goal)
    venv.close()


def test_certify_episodes_and_success_over_certified():
    from agents.policies.planner import certify_episodes, success_over_certified
    from redundant_avoid_env.planning import CERTIFY_CONFIG

    plans = certify_episodes(4, seed=3, env_kwargs={"scenario": "trap"}, n_envs=2,
                             config=CERTIFY_CONFIG.with_(n_initialisations=4))
    assert len(plans) == 4 and all(p.feasible for p in plans)
    summary = success_over_certified(np.array([True, False, True, True]), plans)
    assert summary["certified"] == 4 and summary["success_over_certified"] == 0.75
    with pytest.raises(ValueError, match="episodes"):
        success_over_certified(np.array([True]), plans)


@pytest.mark.parametrize("episode", [69, 169])
def test_moving_trap_episodes_that_once_collided(episode):
    # Episodes of run_episodes(300, seed=20000, trap_moving, n_envs=32) where an earlier planner fell back to the
    # controller and collided: a fast sweep between checked points, and a goal configuration in the obstacle's path.
    from agents.policies.planner import episode_instances

    inst = episode_instances(300, 20000, {"scenario": "trap_moving"}, n_envs=32)[episode]
    policy, kwargs = make_planner_policy(seed=0)
    env = gym.make("RedundantAvoid-v0", **kwargs)
    obs, _ = env.reset(seed=0, options={"scenario": "trap_moving", "q0": inst.q0, "goal": inst.goal,
                                        "centers": inst.centers, "velocities": inst.velocities, "radii": inst.radii})
    for _ in range(200):
        obs, _, terminated, _, info = env.step(policy(obs[None])[0])
        if terminated:
            break
    env.close()
    assert info["is_success"] and not info["collided"]
