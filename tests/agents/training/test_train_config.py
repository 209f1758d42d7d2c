"""TrainConfig: the one description of a training run's settings, the parser generated from it, resume as the first
run's config plus overrides, and config.json records without machine paths."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from agents.training.config import TrainConfig, build_parser, config_from_args, option_names
from agents.training.train import command_line

ROOT = Path(__file__).resolve().parents[3]


def test_every_field_has_one_help_and_the_parser_shows_it() -> None:
    parser = build_parser()
    text = parser.format_help()
    for f in dataclasses.fields(TrainConfig):
        assert f.metadata.get("help"), f.name
    for flag in option_names():
        assert flag in text, flag
    assert "--env-wrapper" not in option_names()  # on the command line it is --shield


def test_parsed_options_build_the_config_and_the_shield_is_an_env_wrapper() -> None:
    parser = build_parser()
    args = parser.parse_args(["--action-mode", "residual", "--shield", "--shield-inner-output", "command",
                              "--hp", "gamma=0.9", "--hp", "n_steps=64", "--total-timesteps", "1e3", "--out", "r"])
    config = config_from_args(args)
    assert config.total_timesteps == 1000 and config.hp == ("gamma=0.9", "n_steps=64") and config.out == Path("r")
    assert config.env_wrapper["shield"]["inner_output"] == "command"
    assert config.env_wrapper["shield"]["horizon"] == 8  # the shield's defaults are filled in
    assert TrainConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config
    with pytest.raises(ValueError, match="unknown wrappers"):
        TrainConfig(env_wrapper={"shields": {}})
    with pytest.raises(ValueError, match="inner_output"):
        TrainConfig(env_wrapper={"shield": {"inner_output": "torque"}})
    with pytest.raises(ValueError, match="unknown TrainConfig fields"):
        config.replace(learning_rate=1.0)


def _run_folder(tmp_path: Path, record: dict) -> Path:
    folder = tmp_path / "run"
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps(record))
    checkpoint = folder / "checkpoints" / "rl_model_512_steps.zip"
    checkpoint.write_bytes(b"")
    return checkpoint


def test_from_run_continues_the_first_config_with_overrides(tmp_path: Path) -> None:
    first = TrainConfig(action_mode="residual", env_id="RedundantAvoidLevel1-v0", seed=3, hp=("gamma=0.9",),
                        stochastic=True, imitate="look_ahead_filter", env_wrapper={"shield": {}},
                        out=tmp_path / "run")
    checkpoint = _run_folder(tmp_path, {"train_config": first.to_dict(), "action_mode": "residual"})
    resumed = TrainConfig.from_run(checkpoint, total_timesteps=2048, hp=("n_steps=64",))
    assert resumed.resume == checkpoint and resumed.total_timesteps == 2048
    assert resumed.hp == ("gamma=0.9", "n_steps=64")  # the first run's, then the given ones (which win)
    assert (resumed.env_id, resumed.seed, resumed.stochastic) == ("RedundantAvoidLevel1-v0", 3, True)
    assert resumed.env_wrapper == first.env_wrapper
    assert resumed.imitate is None  # a resumed run does not warm-start again


def test_from_run_reads_a_run_written_before_train_config_from_its_command_line(tmp_path: Path) -> None:
    record = json.loads((ROOT / "models" / "level1_direct_shield" / "config.json").read_text())
    assert "train_config" not in record
    resumed = TrainConfig.from_run(_run_folder(tmp_path, record), eval_episodes=10)
    assert resumed.env_id == "RedundantAvoidLevel1-v0" and resumed.stochastic and resumed.eval_episodes == 10
    assert resumed.env_wrapper["shield"] == record["env_wrapper"]["shield"]
    assert "n_steps=512" in resumed.hp and resumed.checkpoint_freq == 250_000


def test_the_recorded_command_holds_no_machine_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    monkeypatch.setattr("sys.argv", [str(ROOT / "scripts" / "train_ppo.py"), "--out", "runs/x"])
    assert command_line(None) == ["scripts/train_ppo.py", "--out", "runs/x"]
    monkeypatch.setattr("sys.argv", ["/somewhere/else/bin/redundant-avoid", "train"])
    assert command_line(None) == ["redundant-avoid", "train"]
    assert command_line(["--seed", "1"]) == ["scripts/train_ppo.py", "--seed", "1"]


@pytest.mark.parametrize("config_path", sorted((ROOT / "models").glob("*/config.json")), ids=lambda p: p.parent.name)
def test_shipped_model_configs_hold_no_machine_path_and_a_final_status(config_path: Path) -> None:
    text = config_path.read_text()
    for prefix in ('"/work', '"/tmp', '"/home', '"/Users', "bin/python"):
        assert prefix not in text, prefix
    record = json.loads(text)
    assert record.get("status", "finished") != "running"
    assert "shield" not in record and "cwd" not in record
