"""Pickle-free policy files (``agents.policies.model_files``): the shared ``redundant-avoid/mlp-v1`` format, the
conversion
from SB3 (same actions as SB3's own loader), and the clear refusals of everything else before any step."""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.harness import evaluate, run_episodes
from agents.policies.model_files import FORMAT, MlpPolicy, load_mlp_policy, save_mlp_policy
from agents.policies.registry import resolve_policy
from agents.policies.sb3_files import load_sb3
from redundant_avoid_env.task import observation_size

OBS_DIM = observation_size(6, 1, "joint_velocity")


def write_mlp_folder(folder: Path, obs_dim: int = OBS_DIM, hidden: tuple[int, ...] = (16, 8), seed: int = 0,
                     normalized: bool = True, activation: str = "tanh") -> dict[str, np.ndarray]:
    """An mlp-v1 folder written by hand (json + safetensors, as another tool would), returning its tensors."""
    from safetensors.numpy import save_file

    rng = np.random.default_rng(seed)
    sizes = [obs_dim, *hidden, 6]
    tensors = {}
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        tensors[f"layers.{i}.weight"] = rng.normal(0, 0.5, (n_out, n_in)).astype(np.float32)
        tensors[f"layers.{i}.bias"] = rng.normal(0, 0.1, n_out).astype(np.float32)
    folder.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(folder / "weights.safetensors"))
    mean = rng.normal(0, 0.2, obs_dim) if normalized else None
    var = rng.uniform(0.5, 2.0, obs_dim) if normalized else None
    config = {"format": FORMAT, "env_id": "RedundantAvoid-v0", "env_kwargs": {"action_mode": "joint_velocity"},
              "observation_dim": obs_dim, "action_dim": 6, "hidden_sizes": list(hidden), "activation": activation,
              "observation_mean": None if mean is None else mean.tolist(),
              "observation_var": None if var is None else var.tolist(),
              "observation_clip": 5.0 if normalized else None, "epsilon": 1e-8, "trained_by": "test",
              "source": "tests/agents/policies/test_model_files.py"}
    (folder / "config.json").write_text(json.dumps(config))
    return {**tensors, "mean": mean, "var": var}


def reference_actions(tensors: dict[str, np.ndarray], obs: np.ndarray, n_layers: int, clip: float | None,
                      activation: str = "tanh") -> np.ndarray:
    """The format's definition, written out in float64."""
    x = np.asarray(obs, dtype=np.float64)
    if tensors["mean"] is not None:
        x = (x - tensors["mean"]) / np.sqrt(tensors["var"] + 1e-8)
        x = np.clip(x, -clip, clip) if clip is not None else x
    for i in range(n_layers):
        x = x @ tensors[f"layers.{i}.weight"].T.astype(np.float64) + tensors[f"layers.{i}.bias"]
        if i < n_layers - 1:
            x = np.tanh(x) if activation == "tanh" else np.maximum(x, 0)
    return np.clip(x, -1, 1)


@pytest.mark.parametrize("normalized, activation", [(True, "tanh"), (False, "relu")])
def test_a_hand_written_mlp_folder_acts_by_the_formula(tmp_path: Path, normalized: bool, activation: str) -> None:
    tensors = write_mlp_folder(tmp_path / "p", normalized=normalized, activation=activation)
    policy = load_mlp_policy(tmp_path / "p")
    obs = np.random.default_rng(1).normal(0, 1, (32, OBS_DIM)).astype(np.float32)
    expected = reference_actions(tensors, obs, 3, 5.0 if normalized else None, activation)
    np.testing.assert_allclose(policy(obs), expected, atol=1e-5)
    assert policy(obs[0]).shape == (6,)


def test_an_mlp_folder_is_a_policy_wherever_a_path_is(tmp_path: Path) -> None:
    write_mlp_folder(tmp_path / "p")
    resolved = resolve_policy(str(tmp_path / "p"))
    assert resolved.kind == "model" and resolved.env_kwargs == {"action_mode": "joint_velocity"}
    run = run_episodes(resolved, 8, seed=2, env_kwargs={**resolved.env_kwargs, "scenario": "random"}, n_envs=4)
    assert run.results.episodes == 8
    report = evaluate(str(tmp_path / "p"), episodes=8, seed=2, protocol="strict", n_envs=4)
    assert report.record["config"]["policy_name"] == "p" and report.record["episodes"] == 8
    # The weights file names its folder too.
    assert resolve_policy(str(tmp_path / "p" / "weights.safetensors")).name == "p"


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    policy = MlpPolicy([rng.normal(size=(4, OBS_DIM)), rng.normal(size=(6, 4))], [np.zeros(4), np.ones(6)],
                       observation_mean=np.zeros(OBS_DIM), observation_var=np.ones(OBS_DIM), observation_clip=10.0)
    save_mlp_policy(tmp_path / "p", policy, {"action_mode": "joint_velocity"}, "test", "round trip",
                    extra_config={"algo": "handmade"})
    loaded = load_mlp_policy(tmp_path / "p")
    obs = rng.normal(size=(5, OBS_DIM))
    np.testing.assert_array_equal(loaded(obs), policy(obs))
    assert loaded.config["algo"] == "handmade" and loaded.config["format"] == FORMAT


# ----------------------------------------------------------------------------------------------------------
# Bad files: a clear ValueError, before any step
# ----------------------------------------------------------------------------------------------------------


def _no_step(monkeypatch: pytest.MonkeyPatch) -> None:
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    def fail(*args, **kwargs):
        raise AssertionError("the env was stepped with a policy that should have been refused")

    monkeypatch.setattr(RedundantAvoidVectorEnv, "step", fail)


def test_random_bytes_are_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _no_step(monkeypatch)
    bad = tmp_path / "model.zip"
    bad.write_bytes(np.random.default_rng(0).bytes(2000))
    with pytest.raises(ValueError, match="not a zip archive"):
        evaluate(str(bad), episodes=4, protocol="strict", trust_pickle=True)
    (tmp_path / "w").mkdir()
    write_mlp_folder(tmp_path / "w")
    (tmp_path / "w" / "weights.safetensors").write_bytes(np.random.default_rng(1).bytes(500))
    with pytest.raises(ValueError, match="not a valid safetensors file"):
        resolve_policy(str(tmp_path / "w"))


def test_a_zip_that_is_not_sb3_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "other.zip"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match="not a Stable-Baselines3 model"):
        resolve_policy(str(path), trust_pickle=True)


def test_an_sb3_zip_needs_trust_and_nothing_is_unpickled_without_it(tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    # A crafted archive: SB3's entry names, with a pickle that would run code if loaded.
    path = tmp_path / "model.zip"

    class Boom:
        def __reduce__(self):
            return (exec, ("raise SystemExit('pickle ran')",))

    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps({"policy_class": {":serialized:": pickle.dumps(Boom()).hex()}}))
        archive.writestr("policy.pth", pickle.dumps(Boom()))
    for name in ("load", "loads"):
        monkeypatch.setattr(pickle, name, lambda *a, **k: pytest.fail("unpickled without trust_pickle"))
    with pytest.raises(ValueError, match="--trust-pickle"):
        resolve_policy(str(path))
    with pytest.raises(ValueError, match="trust_pickle=True"):
        load_sb3(path)


def test_a_missing_normaliser_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "p"
    write_mlp_folder(folder, normalized=False)
    config = json.loads((folder / "config.json").read_text())
    config["normalize"] = {"norm_obs": True}  # trained with VecNormalize, statistics lost
    (folder / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="normalisation"):
        resolve_policy(str(folder))


def test_a_wrong_observation_size_is_refused_before_any_step(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _no_step(monkeypatch)
    write_mlp_folder(tmp_path / "p", obs_dim=OBS_DIM + 3)
    with pytest.raises(ValueError, match=f"observations of size {OBS_DIM + 3}"):
        evaluate(str(tmp_path / "p"), episodes=4, protocol="strict")


@pytest.mark.parametrize("change, message", [
    ({"format": "other/v0"}, "format"),
    ({"hidden_sizes": [16, 9]}, "expected tensors|hidden_sizes"),
    ({"observation_dim": 3}, "observation_dim"),
    ({"observation_mean": [0.0] * 3}, "observation_mean"),
    ({"activation": "gelu"}, "activation"),
])
def test_inconsistent_config_is_refused(tmp_path: Path, change: dict, message: str) -> None:
    write_mlp_folder(tmp_path / "p")
    config = json.loads((tmp_path / "p" / "config.json").read_text())
    (tmp_path / "p" / "config.json").write_text(json.dumps({**config, **change}))
    with pytest.raises(ValueError, match=message):
        load_mlp_policy(tmp_path / "p")


# ----------------------------------------------------------------------------------------------------------
# Conversion from SB3: same actions as SB3's own loader
# ----------------------------------------------------------------------------------------------------------


def test_converted_sb3_model_gives_the_same_actions(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import redundant_avoid_env  # noqa: F401
    from agents.training.sb3 import convert_sb3

    run = tmp_path / "run"
    run.mkdir()
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("RedundantAvoid-v0", action_mode="residual")]), clip_obs=3.0)
    venv.reset()
    for _ in range(50):  # non-trivial normaliser statistics
        venv.step(np.random.default_rng(0).uniform(-1, 1, (1, 6)))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=32, device="cpu", seed=0,
                policy_kwargs={"net_arch": {"pi": [32, 16], "vf": [8]}})
    with np.errstate(all="ignore"):
        for p in model.policy.action_net.parameters():  # far from the zero-initialised output
            p.data.normal_(0, 0.5)
    model.save(run / "model.zip")
    venv.save(str(run / "vecnormalize.pkl"))
    (run / "config.json").write_text(json.dumps({"action_mode": "residual", "normalize": {"norm_obs": True},
                                                 "env_kwargs": {"action_mode": "residual"}}))
    sb3_model, normalizer, _ = load_sb3(run, trust_pickle=True)
    from agents.cli import convert_main

    assert convert_main([str(run), "--out", str(tmp_path / "refused")]) == 2  # no consent, nothing written
    assert not (tmp_path / "refused").exists()
    convert_sb3(run, tmp_path / "converted", trust_pickle=True)
    policy = resolve_policy(str(tmp_path / "converted"))
    obs = np.random.default_rng(3).normal(0, 2, (64, sb3_model.observation_space.shape[0])).astype(np.float32)
    expected, _ = sb3_model.predict(normalizer.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(policy.predict(obs), expected, atol=1e-5)
    # The Gaussian's std goes with it, so the converted file can act as PPO trained it (sampling).
    np.testing.assert_allclose(load_mlp_policy(tmp_path / "converted").action_std,
                               np.exp(sb3_model.policy.log_std.detach().numpy()), rtol=1e-6)
    sampled = resolve_policy(str(tmp_path / "converted"), seed=4, deterministic=False).predict(obs)
    assert not np.allclose(sampled, expected, atol=1e-3)
    # The SB3 run itself is refused without consent, accepted with it.
    with pytest.raises(ValueError, match="--trust-pickle"):
        resolve_policy(str(run))
    assert resolve_policy(str(run), trust_pickle=True).kind == "model"
    # Without its vecnormalize.pkl the run would act unnormalised: refused.
    (run / "vecnormalize.pkl").unlink()
    with pytest.raises(ValueError, match="VecNormalize"):
        resolve_policy(str(run), trust_pickle=True)


# ----------------------------------------------------------------------------------------------------------
# Stochastic deployment: the Gaussian PPO trained, sampled from the evaluation's seed
# ----------------------------------------------------------------------------------------------------------


def _stochastic_folder(tmp_path: Path, std: list[float] | None, deterministic: bool = False) -> Path:
    write_mlp_folder(tmp_path / "p")
    config = json.loads((tmp_path / "p" / "config.json").read_text())
    (tmp_path / "p" / "config.json").write_text(json.dumps({**config, "action_std": std,
                                                            "deterministic": deterministic}))
    return tmp_path / "p"


def test_a_stochastic_policy_samples_its_gaussian_reproducibly(tmp_path: Path) -> None:
    std = [0.05, 0.1, 0.2, 0.05, 0.1, 0.3]
    folder = _stochastic_folder(tmp_path, std)
    mean_policy = load_mlp_policy(folder)
    obs = np.repeat(np.random.default_rng(2).normal(0, 1, (1, OBS_DIM)), 4000, axis=0).astype(np.float32)
    mean = mean_policy(obs[:1])[0]
    first = resolve_policy(str(folder), seed=7).predict(obs)
    np.testing.assert_array_equal(first, resolve_policy(str(folder), seed=7).predict(obs))  # same seed, same draws
    assert not np.array_equal(first, resolve_policy(str(folder), seed=8).predict(obs))
    inside = np.all(np.abs(first) < 1.0, axis=0)  # unclipped coordinates: the sample mean and std of the Gaussian
    np.testing.assert_allclose(first.mean(axis=0)[inside], mean[inside], atol=0.02)
    np.testing.assert_allclose(first.std(axis=0)[inside], np.asarray(std)[inside], rtol=0.1)
    assert np.all(np.abs(first) <= 1.0)
    # deterministic=True overrides the file: the mean action.
    np.testing.assert_allclose(resolve_policy(str(folder), deterministic=True).predict(obs[:3]), mean_policy(obs[:3]))


@pytest.mark.parametrize("std, deterministic, message", [
    (None, False, "action_std"),              # an older file cannot be sampled
    ([0.1] * 5, False, "action_std"),         # wrong length
    ([0.1, -0.1, 0.1, 0.1, 0.1, 0.1], True, "action_std"),
    ([0.1] * 6, "no", "deterministic"),
])
def test_bad_stochastic_settings_are_refused(tmp_path: Path, std, deterministic, message: str) -> None:
    folder = _stochastic_folder(tmp_path, std, deterministic)
    with pytest.raises(ValueError, match=message):
        resolve_policy(str(folder))
