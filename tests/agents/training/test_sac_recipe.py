"""``--algo sac``: the SAC recipe of hyperparams/sac.yml trains a few thousand steps into a run folder whose
pickle-free policy acts as SB3's own deterministic SAC action; a resumed run continues; PPO-only options refuse."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from helpers_training import check_resumes_with_its_algorithm, small_off_policy_args, small_off_policy_run  # noqa: E402

from agents.policies.model_files import load_mlp_policy, sb3_to_mlp  # noqa: E402
from agents.policies.sb3_files import load_policy  # noqa: E402
from agents.training.sb3 import default_hyperparams, load_hyperparams, resolve_hyperparams  # noqa: E402
from agents.training.train import main as train_main  # noqa: E402
from redundant_avoid_env import LEVEL_IDS  # noqa: E402

SMALL = small_off_policy_args("sac", "end_effector")


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return small_off_policy_run(tmp_path_factory, "sac", "end_effector")


def test_sac_run_folder_records_sac_and_exports_its_squashed_actor(sac_run: Path) -> None:
    config = json.loads((sac_run / "config.json").read_text())
    assert config["algo"] == "SAC" and config["status"] == "finished" and config["total_timesteps"] >= 2048
    assert config["hyperparams_file"] == "agents/hyperparams/sac.yml"
    assert config["algo_kwargs"]["gradient_steps"] == 2 and config["env_kwargs"]["terminate_on_collision"] is True
    mlp = load_mlp_policy(sac_run)
    assert mlp.output == "tanh" and mlp.action_std is None and (mlp.observation_dim, mlp.action_dim)[1] == 2
    model, normalizer, _ = load_policy(sac_run, trust_pickle=True)
    assert type(model).__name__ == "SAC" and normalizer is None
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1.0, 1.0, size=(64, mlp.observation_dim)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(mlp(obs), expected, atol=1e-5)
    assert np.max(np.abs(mlp(obs))) < 1.0  # squashed, not clipped


def test_the_null_space_recipe_trains_and_its_policy_acts(tmp_path: Path) -> None:
    """``--action-mode end_effector_null_space``: its own sac.yml entry, an 8-number action, a policy that acts."""
    from agents.evaluation.harness import run_episodes
    from agents.policies.registry import resolve_policy

    out = tmp_path / "ns"
    small = [a if a != "end_effector" else "end_effector_null_space" for a in SMALL]
    train_main(["--total-timesteps", "1024", "--out", str(out), *small])
    config = json.loads((out / "config.json").read_text())
    assert config["hyperparams_key"] == "RedundantAvoid-v0-end_effector_null_space" and config["action_dim"] == 8
    assert config["env_kwargs"]["collision_penalty"] == 10.0
    policy = resolve_policy(str(out))
    run = run_episodes(policy, n_episodes=4, seed=5000, env_kwargs=dict(policy.env_kwargs), n_envs=4)
    assert run.results.episodes == 4 and np.all(np.isfinite(run.results.path_length))


def test_clip_and_tanh_outputs_differ_so_the_field_matters(sac_run: Path) -> None:
    mlp = load_mlp_policy(sac_run)
    big = np.full((1, mlp.observation_dim), 50.0, np.float32)
    mlp.output = "clip"
    clipped = mlp(big)
    mlp.output = "tanh"
    assert not np.allclose(clipped, mlp(big))
    model, _, _ = load_policy(sac_run, trust_pickle=True)
    assert sb3_to_mlp(model).output == "tanh"


def test_a_sac_run_resumes_with_its_algorithm(sac_run: Path) -> None:
    check_resumes_with_its_algorithm(sac_run, "sac")


def test_ppo_only_options_and_unknown_sac_arguments_refuse(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        train_main(["--total-timesteps", "512", "--out", str(tmp_path / "a"), "--imitate", "baseline", *SMALL])
    with pytest.raises(SystemExit):
        train_main(["--total-timesteps", "512", "--out", str(tmp_path / "b"), "--hp", "n_epochs=3", *SMALL])
    assert not (tmp_path / "a" / "config.json").exists() and not (tmp_path / "b" / "config.json").exists()


def test_every_sac_entry_is_for_a_level_or_a_training_variant_and_resolves() -> None:
    import yaml

    from redundant_avoid_env import TRAINING_VARIANTS

    document = yaml.safe_load(default_hyperparams("sac").read_text())
    assert document
    for key in document:
        _, raw = load_hyperparams(default_hyperparams("sac"), key)
        hp = resolve_hyperparams(raw, "sac")
        assert key.split("-end_effector")[0] in (*LEVEL_IDS, *TRAINING_VARIANTS)
        assert hp["algo_kwargs"]["buffer_size"] >= 10_000
    with pytest.raises(ValueError, match="unknown hyperparameters"):
        resolve_hyperparams({**raw, "n_epochs": 3}, "sac")
    with pytest.raises(ValueError, match="algo must be one of"):
        resolve_hyperparams(raw, "dqn")


def test_the_exported_actor_keeps_sacs_squashed_gaussian(sac_run: Path) -> None:
    import torch as th

    from agents.policies.model_files import squashed_gaussian_sampler
    from agents.policies.registry import resolve_policy

    mlp = load_mlp_policy(sac_run)
    assert mlp.config["log_std_head"] is True and mlp.log_std_weight is not None
    model, _, _ = load_policy(sac_run, trust_pickle=True)
    obs = np.random.default_rng(1).uniform(-1.0, 1.0, size=(32, mlp.observation_dim)).astype(np.float32)
    with th.no_grad():
        mu, log_std, _ = model.policy.actor.get_action_dist_params(th.as_tensor(obs))
    mean, ours = mlp.mean_and_log_std(obs)
    np.testing.assert_allclose(mean, mu.numpy(), atol=1e-5)
    np.testing.assert_allclose(ours, log_std.numpy(), atol=1e-5)
    first, again, other = (squashed_gaussian_sampler(mlp, s)(obs) for s in (7, 7, 8))
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other) and np.all(np.abs(first) < 1.0)
    # Sampled deployment by path: the same seed gives the same actions, not the mean action.
    sampled = resolve_policy(str(sac_run), seed=7, deterministic=False)
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    venv = RedundantAvoidVectorEnv(num_envs=4, **sampled.env_kwargs)
    observation, _ = venv.reset(seed=5000)
    a, b = sampled.build(venv)(observation), sampled.build(venv)(observation)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, mlp(observation))
    venv.close()


def test_a_log_std_head_must_fit_the_network() -> None:
    from agents.policies.model_files import MlpPolicy

    weights, biases = [np.zeros((4, 3), np.float32), np.zeros((2, 4), np.float32)], [np.zeros(4), np.zeros(2)]
    with pytest.raises(ValueError, match="log-std head"):
        MlpPolicy(weights, biases, "relu", output="tanh", log_std_weight=np.zeros((2, 3)), log_std_bias=np.zeros(2))
    with pytest.raises(ValueError, match="output 'tanh'"):
        MlpPolicy(weights, biases, "relu", log_std_weight=np.zeros((2, 4)), log_std_bias=np.zeros(2))
    with pytest.raises(ValueError, match="no state-dependent log-std"):
        MlpPolicy(weights, biases, "relu", output="tanh").mean_and_log_std(np.zeros((1, 3)))


def test_a_curve_re_measured_from_the_checkpoints_in_the_deployed_mode(sac_run: Path, tmp_path: Path) -> None:
    from agents.evaluation.curves import checkpoint_curve, read_runs, write_learning_curve

    with pytest.raises(ValueError, match="pickle"):
        checkpoint_curve(sac_run, 4, 5000, False, 4)
    sampled = checkpoint_curve(sac_run, 4, 5000, False, 4, trust_pickle=True)
    mean = checkpoint_curve(sac_run, 4, 5000, True, 4, trust_pickle=True)
    steps = [row["timesteps"] for row in sampled]
    assert steps == sorted(steps) and {1024, 2048} <= set(steps) and [r["timesteps"] for r in mean] == steps
    assert all(row["n_episodes"] == 4 and 0.0 <= row["success_rate"] <= 1.0 for row in sampled)
    write_learning_curve(tmp_path / "a", sampled)
    read_steps, scores = read_runs([tmp_path / "a"], "collision_rate")
    assert list(read_steps) == steps and scores.shape == (1, len(steps))


def test_convert_stochastic_writes_a_folder_that_deploys_sampled(sac_run: Path, tmp_path: Path) -> None:
    from agents.cli import convert_main
    from agents.policies.registry import resolve_policy

    checkpoint = min((sac_run / "checkpoints").glob("*.zip"), key=lambda p: int(p.stem.split("_")[-2]))
    assert convert_main([str(checkpoint), "--out", str(tmp_path / "s"), "--trust-pickle", "--stochastic"]) == 0
    assert json.loads((tmp_path / "s" / "config.json").read_text())["deterministic"] is False
    assert convert_main([str(checkpoint), "--out", str(tmp_path / "m"), "--trust-pickle"]) == 0
    assert json.loads((tmp_path / "m" / "config.json").read_text())["deterministic"] is True
    obs = np.random.default_rng(2).uniform(-1, 1, (8, load_mlp_policy(tmp_path / "s").observation_dim))
    sampled = resolve_policy(str(tmp_path / "s"), seed=1).predict(obs.astype(np.float32))
    mean = resolve_policy(str(tmp_path / "m"), seed=1).predict(obs.astype(np.float32))
    assert not np.allclose(sampled, mean)
