"""The CLI reference from the argparse parsers themselves: every ``redundant-avoid`` command and every script of
``scripts/`` is run with ``--help`` under a patched ``ArgumentParser.parse_args`` that hands back the parser
instead of parsing, and each parser's usage, description and arguments are written out. Nothing is hand-copied, so
a new option appears here with the next build."""

from __future__ import annotations

import argparse
import contextlib
import importlib.abc
import importlib.machinery
import importlib.util
import io
import runpy
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from unittest import mock


class _Captured(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__(parser.prog)
        self.parser = parser


@contextlib.contextmanager
def _capturing() -> Iterator[None]:
    original = argparse.ArgumentParser.parse_args, argparse.ArgumentParser.parse_known_args

    def capture(self: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> Any:
        raise _Captured(self)

    argparse.ArgumentParser.parse_args = capture  # type: ignore[method-assign]
    argparse.ArgumentParser.parse_known_args = capture  # type: ignore[method-assign]
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        argparse.ArgumentParser.parse_args, argparse.ArgumentParser.parse_known_args = original


def capture_parser(run: Callable[[], Any]) -> argparse.ArgumentParser | None:
    """The first parser ``run()`` parses with, or None if it parses nothing."""
    with _capturing():
        try:
            run()
        except _Captured as captured:
            return captured.parser
        except SystemExit:
            return None
    return None


def _escape(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ").replace("<", "&lt;").replace("*", "\\*")


def _help(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    if action.help in (None, argparse.SUPPRESS):
        return ""
    formatter = parser._get_formatter()
    return _escape(formatter._expand_help(action))


def _flags(action: argparse.Action) -> str:
    if action.option_strings:
        shown = action.metavar or ("{" + ",".join(map(str, action.choices)) + "}" if action.choices
                                   else action.dest.upper())
        metavar = "" if action.nargs == 0 else f" {shown}"
        if isinstance(action.metavar, tuple):
            metavar = " " + " ".join(action.metavar)
        return ", ".join(f"`{flag}{metavar}`" for flag in action.option_strings)
    return f"`{action.metavar or action.dest}`"


def _default(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    if action.help and ("%(default)" in action.help
                        or isinstance(parser.formatter_class, type)
                        and issubclass(parser.formatter_class, argparse.ArgumentDefaultsHelpFormatter)):
        return ""  # the help text says it already
    if action.option_strings and action.nargs != 0 and action.default not in (None, argparse.SUPPRESS):
        return f"`{action.default!r}`" if not isinstance(action.default, Path) else f"`{action.default}`"
    return ""


def parser_section(parser: argparse.ArgumentParser, heading: str, level: int = 2) -> list[str]:
    usage = parser.format_usage().replace("usage: ", "", 1).strip()
    out = [f"{'#' * level} {heading}", "", "```text", usage, "```", ""]
    if parser.description:
        out += [_escape(parser.description).replace("\\|", "|"), ""]
    rows = [a for a in parser._actions if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]
    if rows:
        defaults = [_default(parser, a) for a in rows]
        if any(defaults):
            out += ["| argument | default | meaning |", "|---|---|---|"]
            out += [f"| {_flags(a)} | {d} | {_help(parser, a)} |" for a, d in zip(rows, defaults, strict=True)]
        else:  # the help texts give the defaults (ArgumentDefaultsHelpFormatter) or there are none
            out += ["| argument | meaning |", "|---|---|"]
            out += [f"| {_flags(a)} | {_help(parser, a)} |" for a in rows]
        out.append("")
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += parser_section(sub, f"`{name}`", level + 1)
    return out


class _Stand_in(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Ray lives in ``.venv-rllib``, not in the docs' env: its modules are stood in for by mocks while a Ray
    script is asked for its parser (the parser itself needs nothing of Ray)."""

    def __init__(self, top: str) -> None:
        self.top = top

    def find_spec(self, name: str, path: Any, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if name == self.top or name.startswith(self.top + "."):
            return importlib.machinery.ModuleSpec(name, self, is_package=True)
        return None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> Any:
        module = mock.MagicMock(name=spec.name)
        module.__path__ = []
        return module

    def exec_module(self, module: Any) -> None:
        pass


def _script_runner(path: Path) -> Callable[[], Any]:
    def run() -> Any:
        saved, before = sys.argv, set(sys.modules)
        sys.argv = [str(path), "--help"]
        stand_in = None
        if importlib.util.find_spec("ray") is None:
            stand_in = _Stand_in("ray")
            sys.meta_path.insert(0, stand_in)
        try:
            return runpy.run_path(str(path), run_name="__main__")
        finally:
            sys.argv = saved
            if stand_in is not None:
                sys.meta_path.remove(stand_in)
                for name in set(sys.modules) - before:  # no mock (nor a module that imported one) stays behind
                    if name == "ray" or name.startswith("ray.") or name == "agents.rllib":
                        del sys.modules[name]

    return run


def pages(out: Path, root: Path) -> dict[Path, str]:
    from agents import cli

    commands = ["(cli-commands)=", "# The `redundant-avoid` command", "",
                "`redundant-avoid COMMAND [options]` (installed by `bash scripts/setup.sh`); each command is also "
                "a script of `scripts/` (see [the scripts](scripts.md)). Generated from the parsers at build "
                "time (`docs/site/_ext/cli_pages.py`).", ""]
    for name, (main, text) in cli.COMMANDS.items():
        parser = capture_parser(lambda main=main: main(["--help"]))
        commands += parser_section(parser, f"`{name}`") if parser else [f"## `{name}`", "", text, ""]
    scripts = ["(cli-scripts)=", "# Scripts", "",
               "Every front end in `scripts/` (thin: each calls the library), as `python scripts/NAME.py "
               "[options]`. Generated from the parsers at build time.", ""]
    for path in sorted((root / "scripts").glob("*.py")):
        parser = capture_parser(_script_runner(path))
        if parser is not None:
            scripts += parser_section(parser, f"`scripts/{path.name}`")
    return {out / "commands.md": "\n".join(commands), out / "scripts.md": "\n".join(scripts)}
