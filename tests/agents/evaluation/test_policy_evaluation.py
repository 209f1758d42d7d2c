"""The policy evaluation harness (vector env) against the direct batched rollout of the controller."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils import seeding

from agents.evaluation.harness import episode_quota, run_episodes
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.config import EnvConfig
from redundant_avoid_env.controller import NullSpaceController
from redundant_avoid_env.evaluation import rollout_strict
from redundant_avoid_env.obstacles import keepout_radii
from redundant_avoid_env.scenarios import Instance
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv


def _zero_policy(observation: np.ndarray) -> np.ndarray:
    return np.zeros((observation.shape[0], 6), dtype=np.float32)


def _episode_set(settings: EnvConfig, seed: int, n_episodes: int, n_envs: int) -> Instance:
    """The instances the harness runs, re-drawn the way each sub-env draws them."""
    instances = []
    for i, count in enumerate(episode_quota(n_episodes, n_envs)):
        rng = seeding.np_random(seed + i)[0]
        for _ in range(count):
            instances.append(settings.draw_instance(rng, None)[0])
    fields = ("q0", "goal", "centers", "velocities", "radii")
    return Instance(*(np.stack([getattr(x, f) for x in instances]) for f in fields))


def test_quota_splits_evenly():
    assert episode_quota(10, 4).tolist() == [3, 3, 2, 2]
    assert episode_quota(4, 4).sum() == 4


@pytest.mark.parametrize("speed_range", [(0.0, 0.0), (0.05, 0.2)])
def test_residual_zero_policy_matches_the_controller_rollout(speed_range):
    env_kwargs = {"action_mode": "residual", "obstacle_speed_range": speed_range}
    run = run_episodes(_zero_policy, n_episodes=40, seed=3, env_kwargs=env_kwargs, n_envs=8)
    settings = RedundantAvoidVectorEnv(num_envs=1, **env_kwargs).settings
    instances = _episode_set(settings, 3, 40, 8)
    keepout = keepout_radii(instances.centers, instances.radii, settings.base_keepout)
    arm = PlanarArm()
    direct = rollout_strict(arm, NullSpaceController(arm, settings.controller_config), instances, frames=200,
                            base_keepout=keepout)
    np.testing.assert_array_equal(run.results.success, direct.success)
    np.testing.assert_array_equal(run.results.collided, direct.collided)
    np.testing.assert_array_equal(run.results.steps_to_goal, direct.steps_to_goal)
    np.testing.assert_allclose(run.results.min_clearance, direct.min_clearance, atol=1e-9)
    np.testing.assert_allclose(run.results.path_length, direct.path_length, atol=1e-9)
    np.testing.assert_allclose(run.results.smoothness, direct.smoothness, atol=1e-9)


def test_same_seed_same_results_and_policies_see_the_same_episodes():
    kwargs = {"action_mode": "joint_velocity"}
    rng = np.random.default_rng(0)

    def random_policy(observation):
        return rng.uniform(-1, 1, (observation.shape[0], 6)).astype(np.float32)

    first = run_episodes(_zero_policy, 12, seed=5, env_kwargs=kwargs, n_envs=4).results
    second = run_episodes(_zero_policy, 12, seed=5, env_kwargs=kwargs, n_envs=4).results
    np.testing.assert_array_equal(first.final_distance, second.final_distance)
    other = run_episodes(random_policy, 12, seed=5, env_kwargs=kwargs, n_envs=4).results
    assert not np.allclose(first.final_distance, other.final_distance)


def test_bad_episode_count():
    with pytest.raises(ValueError, match="n_episodes"):
        run_episodes(_zero_policy, 0, seed=0)


# ----------------------------------------------------------------------------------------------------------
# The library API: evaluate(), the one policy registry, any joint count
# ----------------------------------------------------------------------------------------------------------


def test_wilson_interval_matches_known_values():
    from agents.evaluation.reports import wilson_interval

    lo, hi = wilson_interval(4004, 5000)  # Table 1's success count
    assert lo == pytest.approx(0.78950, abs=1e-5) and hi == pytest.approx(0.81164, abs=1e-5)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    assert wilson_interval(0, 10)[1] == pytest.approx(0.27753, abs=1e-5)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(11, 10)


def test_evaluate_returns_a_report_with_intervals():
    import json

    from agents.evaluation.harness import evaluate

    report = evaluate("baseline", episodes=30, seed=1, protocol="strict", n_envs=6)
    record = json.loads(report.to_json())
    assert record["episodes"] == 30 and record["config"]["engine"] == "env"
    lo, hi = report.success_interval
    assert lo <= report.success_rate <= hi and record["success_rate_ci95"] == [lo, hi]
    assert "success 95 % CI (Wilson)" in report.to_markdown() and "| Success! |" in report.to_markdown()
    with pytest.raises(ValueError, match="moving"):
        evaluate("baseline", episodes=5, moving=True)
    with pytest.raises(ValueError, match="episodes"):
        evaluate("baseline", episodes=0)


def test_builtin_policies_work_on_a_four_link_arm():
    """No joint count is assumed: the arm is the env's (it was 6 in agents/policies/registry.py)."""
    from agents.evaluation.harness import evaluate
    from agents.policies.registry import resolve_policy

    arm = {"link_lengths": (3.0,) * 4}
    for name in ("baseline", "random", "look_ahead_filter"):
        policy = resolve_policy(name, seed=0)
        venv = RedundantAvoidVectorEnv(num_envs=3, **policy.env_kwargs, **arm)
        obs, _ = venv.reset(seed=0)
        action = policy.build(venv)(obs)
        assert action.shape == (3, 4), name
        venv.step(action)
        venv.close()
    report = evaluate("baseline", episodes=8, seed=0, protocol="strict", n_envs=4, **arm)
    assert report.record["episodes"] == 8 and report.record["config"]["env_kwargs"] == arm
    table1 = evaluate("baseline", episodes=8, seed=0, controller="report", **arm)  # the rollout engine, 4 joints
    assert table1.record["config"]["engine"] == "rollout" and table1.record["episodes"] == 8


def test_a_policy_registered_in_one_line_is_everywhere(tmp_path):
    """register_policy once: evaluate, compare, record-video and the imitation warm start all take it."""
    from agents.cli import compare_main, evaluate_main, record_video_main
    from agents.policies import registry as policies

    policies.register_policy("half_speed_test", "helpers_policies:HalfSpeedPolicy",
                             {"action_mode": "joint_velocity"})
    try:
        assert "half_speed_test" in policies.registered_policies()
        assert evaluate_main(["--policy", "half_speed_test", "--protocol", "strict", "--episodes", "4",
                              "--n-envs", "2"]) == 0
        assert compare_main(["--policies", "baseline", "half_speed_test", "--protocol", "strict", "--episodes",
                             "4", "--n-envs", "2"]) == 0
        assert record_video_main(["--scenario", "free", "--policy", "half_speed_test", "--out", str(tmp_path),
                                  "--max-steps", "3", "--no-mp4", "--gif-size", "32"]) == 0
        assert (tmp_path / "free_half_speed_test_ep0.gif").is_file()
        teacher = policies.resolve_policy("half_speed_test").build(
            RedundantAvoidVectorEnv(num_envs=2, action_mode="joint_velocity"))
        assert teacher(np.zeros((2, 30), np.float32)).shape == (2, 6)
    finally:
        policies._REGISTRY.pop("half_speed_test", None)


def test_a_stateful_policy_hears_of_every_episode_start():
    from helpers_policies import CountingPolicy

    from agents.policies import registry as policies

    policies.register_policy("counting_test", "helpers_policies:CountingPolicy", {"action_mode": "residual"})
    try:
        run = run_episodes(policies.resolve_policy("counting_test"), 7, seed=0,
                           env_kwargs={"action_mode": "residual", "max_episode_steps": 20}, n_envs=3)
        starts = np.array(CountingPolicy.instances[-1].starts)
        assert starts[0].all()  # the first reset starts every sub-env
        # Every finished episode is followed by a start in its sub-env: at least the quota of each.
        assert (starts[1:].sum(axis=0) >= episode_quota(7, 3)).all()
        zero = run_episodes(_zero_policy, 7, seed=0, env_kwargs={"action_mode": "residual", "max_episode_steps": 20},
                            n_envs=3)
        np.testing.assert_array_equal(run.results.success, zero.results.success)
    finally:
        policies._REGISTRY.pop("counting_test", None)
