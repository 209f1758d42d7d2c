"""The policy evaluation harness (vector env) against the direct batched rollout of the controller."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils import seeding

from agents.evaluation import episode_quota, run_episodes
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.controller import NullSpaceController
from redundant_avoid_env.env import EnvSettings
from redundant_avoid_env.evaluation import rollout_strict
from redundant_avoid_env.obstacles import keepout_radii
from redundant_avoid_env.scenarios import Instance
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv


def _zero_policy(observation: np.ndarray) -> np.ndarray:
    return np.zeros((observation.shape[0], 6), dtype=np.float32)


def _episode_set(settings: EnvSettings, seed: int, n_episodes: int, n_envs: int) -> Instance:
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
