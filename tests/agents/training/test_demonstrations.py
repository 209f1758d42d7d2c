"""Planner demonstrations across processes (agents/training/demonstrations.py), DAgger labels, the direct policy's
view of
them, the .npz files, and the whole imitation pipeline of the training front end on a tiny budget."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("gtsam")

from agents.policies.model_files import MlpPolicy  # noqa: E402
from agents.training.demonstrations import (  # noqa: E402
    COLLECTION_ENV_KWARGS,
    Demonstrations,
    collect_demonstrations,
    collection_env_kwargs,
    direct_observations,
)
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv  # noqa: E402

LEVEL1 = "RedundantAvoidLevel1-v0"
OPTIONS = {"link_features": True, "obstacle_side_features": True}


@pytest.fixture(scope="module")
def demos() -> Demonstrations:
    return collect_demonstrations("planner", LEVEL1, episodes=4, seed=7, workers=2, n_envs=2, env_kwargs=OPTIONS)


def test_planner_demonstrations_are_complete_episodes_of_the_teacher(demos: Demonstrations) -> None:
    assert demos.n_episodes == 4 and demos.meta["workers"] == 2
    n = len(demos)
    assert n == int(demos.episode_length.sum())  # every recorded step belongs to a finished episode
    assert demos.observations.shape == (n, RedundantAvoidVectorEnv(
        num_envs=1, **collection_env_kwargs(LEVEL1, OPTIONS)).observation_layout.size)
    assert demos.actions.shape == demos.commands.shape == demos.executed.shape == (n, 6)
    assert demos.dones.sum() == 4 and np.all(demos.teacher_acted)
    np.testing.assert_array_equal(demos.executed, demos.actions)  # no learner: the teacher acts
    assert demos.success_rate == 1.0 and demos.collision_rate == 0.0  # the planner solves these trap episodes
    # The direct policy's target is the command the residual applies: clip(c + 2 a).
    layout = RedundantAvoidVectorEnv(num_envs=1, **collection_env_kwargs(LEVEL1, OPTIONS)).observation_layout
    controller = layout.controller_command(demos.observations)
    np.testing.assert_allclose(demos.commands, np.clip(controller + 2.0 * demos.actions, -1, 1), atol=1e-6)
    assert np.abs(demos.actions).max() > 0.05  # the planner does act through the residual
    # Returns: the last step of each episode returns its own reward.
    np.testing.assert_allclose(demos.returns[demos.dones], demos.rewards[demos.dones], atol=1e-5)


def test_npz_round_trip_without_pickles(demos: Demonstrations, tmp_path) -> None:
    path = demos.save(tmp_path / "d.npz")
    with np.load(path, allow_pickle=False) as data:
        assert json.loads(str(data["meta"]))["teacher"] == "planner"
    again = Demonstrations.load(path)
    for name in ("observations", "actions", "commands", "returns", "episode", "episode_success"):
        np.testing.assert_array_equal(getattr(again, name), getattr(demos, name))
    both = Demonstrations.concatenate([demos, again])
    assert len(both) == 2 * len(demos) and both.n_episodes == 8 and both.episode.max() == 7


def test_direct_observation_is_the_joint_velocity_env_observation() -> None:
    kwargs = collection_env_kwargs(LEVEL1, OPTIONS)
    residual = RedundantAvoidVectorEnv(num_envs=3, **kwargs)
    direct_kwargs = {**kwargs, "action_mode": "joint_velocity"}
    direct = RedundantAvoidVectorEnv(num_envs=3, **direct_kwargs)
    a, _ = residual.reset(seed=5)
    b, _ = direct.reset(seed=5)
    layout = residual.observation_layout
    np.testing.assert_array_equal(direct_observations(a, layout), b)
    rng = np.random.default_rng(0)
    for _ in range(10):
        command = rng.uniform(-1, 1, (3, 6))
        controller = layout.controller_command(a)
        a, *_ = residual.step(((command - controller) / 2.0).astype(np.float32))
        b, *_ = direct.step(command.astype(np.float32))
        np.testing.assert_allclose(direct_observations(a, layout), b, atol=2e-6)


@pytest.mark.parametrize("scale", [2.0, 0.5])
def test_dagger_round_labels_the_learners_states(scale: float) -> None:
    layout = RedundantAvoidVectorEnv(num_envs=1, **collection_env_kwargs(LEVEL1, OPTIONS)).observation_layout
    rng = np.random.default_rng(1)
    learner = MlpPolicy([rng.normal(0, 0.1, (8, layout.size)), rng.normal(0, 0.1, (6, 8))],
                        [np.zeros(8), np.full(6, 0.3)])
    dagger = collect_demonstrations("planner", LEVEL1, episodes=2, seed=9, workers=1, n_envs=2, env_kwargs=OPTIONS,
                                    learner=learner, learner_scale=scale, replan_tolerance=0.1)
    assert not np.any(dagger.teacher_acted) and dagger.meta["env_kwargs"]["terminate_on_collision"]
    # The learner's residual (at its own scale) is executed as the collection's residual (scale 2) that applies
    # the same command.
    controller = layout.controller_command(dagger.observations)
    applied = np.clip(controller + scale * learner(dagger.observations), -1.0, 1.0)
    np.testing.assert_allclose(dagger.executed, (applied - controller) / 2.0, atol=1e-6)
    assert not np.allclose(dagger.executed, dagger.actions)  # the labels are the planner's, not the learner's
    assert np.all(np.abs(dagger.actions) <= 1.0)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"episodes": 0}, "episodes must be an integer >= 1"),
    ({"learner_mode": "torque"}, "learner_mode must be"),
    ({"teacher_fraction": 1.5}, "teacher_fraction must be in"),
    ({"env_id": "RedundantAvoid-v9"}, "env_id must be one of"),
])
def test_bad_arguments_are_clear_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        collect_demonstrations(**{"teacher": "planner", "env_id": LEVEL1, "episodes": 2, **kwargs})


def test_collection_keeps_the_level_and_the_planners_action_settings() -> None:
    kwargs = collection_env_kwargs("RedundantAvoidLevel2-v0", {"action_mode": "joint_velocity", "scenario": "random",
                                                               "link_features": True})
    assert kwargs["scenario"] == "crowded" and kwargs["link_features"]
    assert {k: kwargs[k] for k in COLLECTION_ENV_KWARGS} == COLLECTION_ENV_KWARGS


@pytest.mark.parametrize("action_mode", ["residual", "joint_velocity"])
def test_training_front_end_runs_the_whole_pipeline_on_a_tiny_budget(tmp_path, action_mode: str) -> None:
    """Demonstrations (2 processes), behaviour cloning, one DAgger round, PPO fine-tuning, the exported policy
    evaluated on the level."""
    pytest.importorskip("stable_baselines3")
    from agents.evaluation.harness import evaluate
    from agents.training.train import main

    out = tmp_path / action_mode
    config = main(["--env-id", LEVEL1, "--action-mode", action_mode, "--imitate", "planner", "--demo-episodes", "4",
                   "--dagger", "1", "--dagger-episodes", "2", "--demo-envs", "2", "--imitate-epochs", "3",
                   "--dagger-replan-steps", "50",
                   "--total-timesteps", "256", "--n-envs", "2", "--hp", "n_steps=128", "--hp", "batch_size=128",
                   "--eval-freq", "0", "--checkpoint-freq", "0", "--no-progress-bar", "--verbose", "0",
                   "--seed", "3", "--out", str(out)])
    rounds = config["imitation"]["rounds"]
    assert [r["round"] for r in rounds] == [0, 1] and rounds[0]["teacher_success"] == 1.0
    assert rounds[1]["aggregated_states"] > rounds[0]["states"]
    assert rounds[0]["action_mse"] < rounds[0]["zero_action_mse"]  # the clone learned something of the planner
    assert config["env_id"] == LEVEL1 and config["env_kwargs"]["scenario"] == "trap"
    assert config["env_kwargs"]["obstacle_side_features"] is True  # the level's hyperparameter entry
    for name in ("round_0.npz", "round_1.npz", "clone_0/weights.safetensors", "clone_1/config.json"):
        assert (out / "imitation" / name).is_file(), name
    report = evaluate(str(out), 2, 11, env_id=LEVEL1, n_envs=2)
    assert report.record["policy"]["env_kwargs"]["action_mode"] == action_mode if "policy" in report.record else True
    assert sum(r.success.size for r in report.results.values()) == 2
