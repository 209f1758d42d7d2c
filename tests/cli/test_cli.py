"""The command line: scripts are thin front ends of ``agents.cli``, and every ``--help`` lists every option."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

from agents import cli

ROOT = Path(__file__).resolve().parents[2]
FRONT_ENDS = {"evaluate": "evaluate", "compare": "compare", "ablation": "ablation", "demo": "demo",
              "record_video": "record-video", "train_ppo": "train", "plot_learning_curves": "plot-learning-curves"}


@pytest.mark.parametrize("script", sorted(FRONT_ENDS))
def test_scripts_are_short_front_ends(script: str) -> None:
    source = (ROOT / "scripts" / f"{script}.py").read_text()
    assert len(source.splitlines()) < 40
    assert "sys.path" not in source
    imported = {node.module for node in ast.walk(ast.parse(source)) if isinstance(node, ast.ImportFrom)}
    imported |= {alias.name for node in ast.walk(ast.parse(source)) if isinstance(node, ast.Import)
                 for alias in node.names}
    siblings = {p.stem for p in (ROOT / "scripts").glob("*.py")}
    assert not imported & siblings, imported & siblings
    assert imported <= {"sys", "agents.cli", "agents.training.train"}


def _options_used(function) -> set[str]:
    """``--options`` a command's parser defines, read from the parser the command builds."""
    import inspect

    return set(re.findall(r'add_argument\(\s*"(--[a-z0-9-]+)"', inspect.getsource(function)))


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_every_help_lists_every_option(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    function, _ = cli.COMMANDS[command]
    with pytest.raises(SystemExit) as exit_info:
        function(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    expected = _options_used(function)
    if command in ("evaluate", "compare"):
        expected |= _options_used(cli.add_evaluation_options)
    if command == "compare":  # compare runs every policy on the env engine
        expected -= {"--policy", "--engine"}
    if command == "train":
        from agents.training import config

        expected |= _options_used(config.build_parser) | set(config.option_names())
    if command == "demo":  # the demo's own parser
        from agents.evaluation import demo

        expected = _options_used(demo.demo_main)
    if command == "bench":
        expected = {"--json"}  # the env benchmark's own parser
    missing = sorted(option for option in expected if option not in text)
    assert not missing, missing


def test_compare_help_shows_the_evaluation_options(capsys: pytest.CaptureFixture[str]) -> None:
    """It used to pass them on to evaluate.py unseen."""
    with pytest.raises(SystemExit):
        cli.compare_main(["--help"])
    text = capsys.readouterr().out
    for option in ("--scenario", "--protocol", "--moving", "--episodes", "--seed", "--n-envs", "--trust-pickle"):
        assert option in text


def test_unknown_compare_option_is_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.compare_main(["--policies", "baseline", "--no-such-option"])
    assert "unrecognized arguments" in capsys.readouterr().err


def test_redundant_avoid_dispatches(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("evaluate", "compare", "train", "record-video", "bench"):
        assert name in out
    assert cli.main(["nonsense"]) == 2
    assert cli.main(["evaluate", "--scenario", "free", "--frames", "5"]) == 0
    assert "| free |" in capsys.readouterr().out


def test_console_entry_point_is_installed() -> None:
    from importlib.metadata import entry_points

    (point,) = [p for p in entry_points(group="console_scripts") if p.name == "redundant-avoid"]
    assert point.value == "agents.cli:main"
    done = subprocess.run([sys.executable, "-c", "from agents.cli import main; raise SystemExit(main(['--help']))"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "record-video" in done.stdout
