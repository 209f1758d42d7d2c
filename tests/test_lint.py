"""The repository passes ruff with the project's own settings (pyproject.toml ``[tool.ruff]``), so that CI keeps it
clean: a new finding fails the suite, with ruff's report as the message."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff() -> list[str]:
    beside = Path(sys.executable).with_name("ruff")  # the dev extra's, in this interpreter's environment
    if beside.is_file():
        return [str(beside)]
    found = shutil.which("ruff")
    if found is None:
        pytest.skip("ruff is not installed (the dev extra)")
    return [found]


def test_the_repository_passes_ruff() -> None:
    out = subprocess.run([*_ruff(), "check", "--output-format", "concise", "--no-cache", "."], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr


def test_ruff_would_report_a_finding(tmp_path: Path) -> None:
    """The check can fail: the same settings flag an unused import."""
    (tmp_path / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text())
    (tmp_path / "bad.py").write_text("import os\n")
    out = subprocess.run([*_ruff(), "check", "--no-cache", "."], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 1 and "F401" in out.stdout
