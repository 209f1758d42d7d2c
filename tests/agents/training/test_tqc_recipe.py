"""``--algo tqc``: the TQC recipe of hyperparams/tqc.yml (sb3-contrib) trains a few thousand steps into a run folder
whose pickle-free policy acts as TQC's own deterministic action and samples its squashed Gaussian; its checkpoints
convert and resume as TQC; every entry resolves to TQC's own arguments."""

from __future__ import annotations

import inspect
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")

import sb3_contrib  # noqa: E402
from helpers_training import check_resumes_with_its_algorithm, small_off_policy_run  # noqa: E402
from sb3_contrib import TQC  # noqa: E402

from agents.policies.model_files import load_mlp_policy, sb3_to_mlp  # noqa: E402
from agents.policies.sb3_files import algorithm_of, load_policy  # noqa: E402


@pytest.fixture(scope="module")
def tqc_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # The shipped recipe of models/level0_ee_ns_tqc_p30, by the entry of its training variant's id.
    return small_off_policy_run(tmp_path_factory, "tqc", "end_effector_null_space",
                                extra=["--hyperparams-key", "RedundantAvoidPenalized-v0"])


def test_a_tqc_run_records_tqc_and_its_exported_actor_is_tqcs(tqc_run: Path) -> None:
    import torch as th

    config = json.loads((tqc_run / "config.json").read_text())
    assert config["algo"] == "TQC" and config["status"] == "finished" and config["total_timesteps"] >= 2048
    assert config["hyperparams_file"] == "agents/hyperparams/tqc.yml" and config["action_dim"] == 8
    assert config["hyperparams_key"] == "RedundantAvoidPenalized-v0"
    assert config["algo_kwargs"]["top_quantiles_to_drop_per_net"] == 2
    assert config["env_kwargs"]["collision_penalty"] == 30  # the variant's reward, added by the loader
    assert config["env_kwargs"]["proximity_penalty"] == 1.0 and config["env_kwargs"]["terminate_on_collision"]
    assert config["versions"]["sb3_contrib"] == sb3_contrib.__version__
    model, normalizer, _ = load_policy(tqc_run, trust_pickle=True)
    assert type(model) is TQC and normalizer is None
    assert model.critic.n_quantiles == 25 and model.critic.n_critics == 2
    mlp = load_mlp_policy(tqc_run)
    assert mlp.output == "tanh" and mlp.config["log_std_head"] is True
    obs = np.random.default_rng(0).uniform(-1.0, 1.0, size=(64, mlp.observation_dim)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(mlp(obs), expected, atol=1e-5)
    with th.no_grad():
        mu, log_std, _ = model.policy.actor.get_action_dist_params(th.as_tensor(obs))
    mean, ours = mlp.mean_and_log_std(obs)
    np.testing.assert_allclose(mean, mu.numpy(), atol=1e-5)
    np.testing.assert_allclose(ours, log_std.numpy(), atol=1e-5)
    assert sb3_to_mlp(model).output == "tanh"


def test_a_tqc_checkpoint_is_known_as_tqc_and_converts_sampled(tqc_run: Path, tmp_path: Path) -> None:
    from agents.cli import convert_main
    from agents.evaluation.harness import run_episodes
    from agents.policies.registry import resolve_policy

    checkpoint = min((tqc_run / "checkpoints").glob("*.zip"), key=lambda p: int(p.stem.split("_")[-2]))
    assert algorithm_of(checkpoint, {}) is TQC  # from the archive's JSON alone, nothing unpickled
    assert convert_main([str(checkpoint), "--out", str(tmp_path / "s"), "--trust-pickle", "--stochastic"]) == 0
    assert json.loads((tmp_path / "s" / "config.json").read_text())["deterministic"] is False
    policy = resolve_policy(str(tmp_path / "s"), seed=1)
    run = run_episodes(policy, n_episodes=4, seed=5000, env_kwargs=dict(policy.env_kwargs), n_envs=4)
    assert run.results.episodes == 4 and np.all(np.isfinite(run.results.path_length))


def test_a_tqc_run_resumes_with_its_algorithm(tqc_run: Path) -> None:
    check_resumes_with_its_algorithm(tqc_run, "tqc")


def test_every_tqc_entry_is_for_a_level_resolves_and_is_sacs_recipe() -> None:
    import yaml

    from agents.training.sb3 import default_hyperparams, load_hyperparams, resolve_hyperparams
    from redundant_avoid_env import LEVEL_IDS, TRAINING_VARIANTS

    tqc = yaml.safe_load(default_hyperparams("tqc").read_text())
    sac = yaml.safe_load(default_hyperparams("sac").read_text())
    tqc_args = set(inspect.signature(TQC.__init__).parameters) - {"self", "env", "_init_setup_model"}
    assert set(tqc) == set(sac)
    for key in tqc:
        _, raw = load_hyperparams(default_hyperparams("tqc"), key)
        hp = resolve_hyperparams(raw, "tqc")
        assert key.split("-end_effector")[0] in (*LEVEL_IDS, *TRAINING_VARIANTS)
        assert set(hp["algo_kwargs"]) <= tqc_args
        # The same recipe as SAC's but for TQC's own critics, so a difference is the algorithm's.
        shared = {k: v for k, v in tqc[key].items() if k not in ("top_quantiles_to_drop_per_net", "policy_kwargs")}
        assert shared == {k: v for k, v in sac[key].items() if k != "policy_kwargs"}
    with pytest.raises(ValueError, match="unknown hyperparameters"):
        resolve_hyperparams({**raw, "n_epochs": 3}, "tqc")
    with pytest.raises(ValueError, match="unknown hyperparameters"):
        resolve_hyperparams({**raw, "top_quantiles_to_drop_per_net": 2}, "sac")


def test_the_algo_option_offers_every_trainable_algorithm() -> None:
    from agents.training.config import build_parser
    from agents.training.sb3 import ALGORITHMS

    action = next(a for a in build_parser()._actions if a.dest == "algo")
    assert tuple(action.choices) == tuple(ALGORITHMS) == ("ppo", "sac", "tqc")


def test_refill_buffer_fills_the_resumed_replay_buffer_with_no_update(tqc_run: Path, tmp_path: Path) -> None:
    import torch as th

    from agents.training.config import TrainConfig
    from agents.training.sb3 import make_train_env
    from agents.training.train import refill_replay_buffer, train

    checkpoint = min((tqc_run / "checkpoints").glob("*.zip"), key=lambda p: int(p.stem.split("_")[-2]))
    record = json.loads((tqc_run / "config.json").read_text())
    env = make_train_env(record["env_kwargs"], 4, 7, None)
    model = TQC.load(str(checkpoint), env=env, device="cpu")
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    start, steps = model.num_timesteps, model.gradient_steps
    assert model.replay_buffer.size() == 0 and start > model.learning_starts  # the policy acts, not uniform noise
    refill_replay_buffer(model, 256)
    assert model.replay_buffer.size() * model.n_envs == 256 and model.num_timesteps == start + 256
    assert model.gradient_steps == steps
    assert all(th.equal(before[k], v) for k, v in model.policy.state_dict().items())  # no gradient step
    env.close()

    out = tmp_path / "refilled"
    config = TrainConfig.from_run(checkpoint, out=out, total_timesteps=start + 1024, refill_buffer=512,
                                  progress_bar=False, verbose=0)
    train(config)
    resumed = json.loads((out / "config.json").read_text())
    assert resumed["segments"][-1]["refill_buffer_steps"] == 512
    assert resumed["segments"][-1]["start_timesteps"] == start + 512 and resumed["total_timesteps"] >= start + 1024


def test_refill_buffer_is_refused_without_an_off_policy_resume(tqc_run: Path, tmp_path: Path) -> None:
    from agents.training.config import TrainConfig
    from agents.training.train import train

    checkpoint = min((tqc_run / "checkpoints").glob("*.zip"), key=lambda p: int(p.stem.split("_")[-2]))
    with pytest.raises(ValueError, match="--refill-buffer must be >= 0"):
        train(TrainConfig.from_run(checkpoint, out=tmp_path / "a", refill_buffer=-1))
    with pytest.raises(ValueError, match="needs --resume"):
        train(TrainConfig(algo="tqc", action_mode="end_effector", out=tmp_path / "b", refill_buffer=64))
    with pytest.raises(ValueError, match="PPO has none"):
        train(TrainConfig.from_run(checkpoint, out=tmp_path / "c", algo="ppo", refill_buffer=64))
    with pytest.raises(ValueError, match="PPO has none"):
        train(TrainConfig(algo="ppo", action_mode="end_effector", out=tmp_path / "c", save_replay_buffer=True))
    assert not any((tmp_path / name).exists() for name in "abc")


def test_save_replay_buffer_keeps_it_with_the_checkpoints_and_resume_loads_it(tmp_path_factory, tmp_path,
                                                                            capsys) -> None:
    from agents.policies.run_folder import RunFolder
    from agents.training.config import TrainConfig
    from agents.training.train import train

    run = small_off_policy_run(tmp_path_factory, "tqc", "end_effector", total_timesteps=1024,
                               extra=["--save-replay-buffer"])
    checkpoint = max((run / "checkpoints").glob("*_steps.zip"), key=lambda p: int(p.stem.split("_")[-2]))
    buffer = RunFolder.find_replay_buffer(checkpoint)
    assert buffer is not None and buffer.name == f"rl_model_replay_buffer_{checkpoint.stem.split('_')[-2]}_steps.pkl"
    assert RunFolder.find_replay_buffer(run / "model.zip") == run / "replay_buffer.pkl"
    model = TQC.load(str(checkpoint), device="cpu")
    model.load_replay_buffer(str(buffer))
    saved = model.replay_buffer.size() * model.n_envs
    assert saved >= 1024 - 4  # every step taken before the checkpoint

    capsys.readouterr()
    train(TrainConfig.from_run(checkpoint, out=tmp_path / "resumed", total_timesteps=2048, progress_bar=False,
                               verbose=0))
    assert f"loaded the replay buffer {buffer} ({saved} transitions)" in capsys.readouterr().err
    record = json.loads((tmp_path / "resumed" / "config.json").read_text())
    assert record["segments"][-1]["replay_buffer"] == str(buffer)
    assert (tmp_path / "resumed" / "replay_buffer.pkl").is_file()  # the setting carries over to the resumed run


def test_prune_replay_buffers_keeps_the_latest_and_nothing_else_goes(tmp_path: Path) -> None:
    from agents.training.callbacks import prune_replay_buffers

    names = [f"rl_model_replay_buffer_{n}_steps.pkl" for n in (2048, 1024, 10240)]  # 10240 > 2048 numerically
    others = ["rl_model_1024_steps.zip", "rl_model_vecnormalize_1024_steps.pkl", "other_replay_buffer_5_steps.pkl"]
    for name in names + others:
        (tmp_path / name).write_bytes(b"x")
    assert prune_replay_buffers(tmp_path, "rl_model", 0) == [] and len(list(tmp_path.iterdir())) == 6
    deleted = prune_replay_buffers(tmp_path, "rl_model", 2)
    assert [p.name for p in deleted] == ["rl_model_replay_buffer_1024_steps.pkl"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names[0:1] + names[2:] + others)
    prune_replay_buffers(tmp_path, "rl_model", 1)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names[2:] + others)
    for bad in (-1, 1.5, True, "1"):
        with pytest.raises(ValueError, match="keep must be an integer >= 0"):
            prune_replay_buffers(tmp_path, "rl_model", bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names[2:] + others)  # a refused call deletes nothing


def test_a_long_run_keeps_only_the_latest_checkpoint_buffer(tmp_path_factory) -> None:
    from agents.policies.run_folder import RunFolder

    run = small_off_policy_run(tmp_path_factory, "tqc", "end_effector", total_timesteps=3072,
                               extra=["--save-replay-buffer"])
    checkpoints = sorted((run / "checkpoints").glob("*_steps.zip"), key=lambda p: int(p.stem.split("_")[-2]))
    assert len(checkpoints) == 3  # every checkpoint stays
    buffers = list((run / "checkpoints").glob("*_replay_buffer_*"))
    assert buffers == [RunFolder.find_replay_buffer(checkpoints[-1])]
    assert [RunFolder.find_replay_buffer(c) for c in checkpoints[:-1]] == [None, None]


def test_replay_buffers_kept_is_checked_before_any_work(tmp_path: Path) -> None:
    from agents.training.config import TrainConfig
    from agents.training.train import train

    with pytest.raises(ValueError, match="--replay-buffers-kept must be an integer >= 0"):
        train(TrainConfig(algo="tqc", action_mode="end_effector", out=tmp_path / "a", save_replay_buffer=True,
                          replay_buffers_kept=-1))
    assert not (tmp_path / "a").exists()


def test_env_id_of_the_training_variant_trains_its_recipe_and_records_its_level(tqc_run: Path,
                                                                                tmp_path_factory) -> None:
    from redundant_avoid_env.levels.penalized import TRAINING_REWARD

    run = small_off_policy_run(tmp_path_factory, "tqc", "end_effector_null_space", total_timesteps=1024,
                               extra=["--env-id", "RedundantAvoidPenalized-v0"])
    config = json.loads((run / "config.json").read_text())
    by_key = json.loads((tqc_run / "config.json").read_text())
    # The same entry and env as training by --hyperparams-key; the policy acts and is evaluated in level 0.
    assert config["hyperparams_key"] == by_key["hyperparams_key"] == "RedundantAvoidPenalized-v0"
    assert config["env_kwargs"] == by_key["env_kwargs"]
    assert all(config["env_kwargs"][name] == value for name, value in TRAINING_REWARD.items())
    assert config["env_id"] == "RedundantAvoid-v0" and config["training_env_id"] == "RedundantAvoidPenalized-v0"
    policy = load_mlp_policy(run)
    assert policy.config["env_id"] == "RedundantAvoid-v0"
    assert all(policy.config["env_kwargs"][name] == value for name, value in TRAINING_REWARD.items())
    assert "training_env_id" not in by_key  # a level's or the default env's run records no second id


def test_env_id_names_the_levels_and_the_variants_when_unknown(tmp_path: Path) -> None:
    from agents.training.config import TrainConfig
    from agents.training.train import train

    with pytest.raises(ValueError, match=r"--env-id must be a level .* or a training variant .*Penalized"):
        train(TrainConfig(algo="tqc", action_mode="end_effector", out=tmp_path / "a", env_id="RedundantAvoid-v9"))
    assert not (tmp_path / "a").exists()
