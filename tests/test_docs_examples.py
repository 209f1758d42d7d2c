"""The Extending page's worked examples (docs/site/examples/*.py, shown there by literalinclude) run as they are
printed: each in its own process (they register scenarios, levels and policies, which must not leak into the
other tests), and each asserts what the page says it does."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "docs" / "site" / "examples").glob("*.py"))


def test_every_example_is_on_the_extending_page() -> None:
    page = (ROOT / "docs" / "site" / "extending.md").read_text()
    assert EXAMPLES
    for example in EXAMPLES:
        assert f"examples/{example.name}" in page, example.name


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs(example: Path, tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(
        os.pathsep), OPENBLAS_NUM_THREADS="1")
    result = subprocess.run([sys.executable, str(example)], cwd=tmp_path, env=env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr[-4000:]
    assert result.stdout.strip(), "an example prints what it found"
