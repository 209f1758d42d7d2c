"""The documentation site builds with warnings as errors and every reference resolved (``-W -n``), and its
generated pages say what the code and the committed results say."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("myst_parser")
pytest.importorskip("furo")

import redundant_avoid_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "docs" / "site"
sys.path.insert(0, str(SITE / "_ext"))


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("docs_build")
    result = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "-n", "--keep-going", "-q", "-b", "html", "-d", str(out / ".doctrees"),
         str(SITE), str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, f"sphinx-build -W -n failed:\n{result.stderr[-6000:]}"
    return out


def test_site_builds_without_warnings(built: Path) -> None:
    for page in ("index", "getting_started", "environments", "policies", "training", "leaderboard", "results",
                 "performance", "reliability", "extending", "api", "cli"):
        assert (built / f"{page}.html").exists(), page


def test_one_generated_page_per_registered_level(built: Path) -> None:
    import env_pages

    for env_id in redundant_avoid_env.LEVELS:
        html = (built / "generated" / "envs" / f"{env_pages.slug(env_id)}.html").read_text()
        assert f"gymnasium.make(&quot;{env_id}&quot;)" in html or f'gymnasium.make("{env_id}")' in html
        for heading in ("Action space", "Observation space", "Rewards", "Info keys", "Scenarios", "Episode end",
                        "Arguments", "Version History"):
            assert heading in html, (env_id, heading)


def test_leaderboard_lists_only_policies_that_ran() -> None:
    import leaderboard_page

    cells = json.loads((ROOT / "docs" / "figures" / "leaderboard.json").read_text())
    text = leaderboard_page.page(ROOT / "docs" / "figures" / "leaderboard.json", ROOT)
    assert "n/a" not in text
    ran_levels = {c["env_id"] for c in cells}
    for env_id, level in redundant_avoid_env.LEVELS.items():
        if env_id not in ran_levels:  # a level the leaderboard has not run: no section
            assert f"`{env_id}`" not in text.split("## ")[0]
            continue
        section = text.split(f"## Level {level.level}: `{env_id}`", 1)[1].split("\n## ", 1)[0]
        table = section.split("Not run on this level", 1)[0]
        ran = {c["policy"] for c in cells if c["env_id"] == env_id and "record" in c}
        skipped = {c["policy"] for c in cells if c["env_id"] == env_id and "record" not in c}
        for policy in ran:
            assert f"`{policy}`" in table, (env_id, policy)
        for policy in skipped - ran:
            assert f"`{policy}`" not in table, (env_id, policy)


def test_leaderboard_table_follows_the_json(tmp_path: Path) -> None:
    import leaderboard_page

    cells = json.loads((ROOT / "docs" / "figures" / "leaderboard.json").read_text())
    one = next(c for c in cells if c["env_id"] == "RedundantAvoid-v0" and c["policy"] == "baseline")
    one["record"]["success_rate"] = 0.123
    path = tmp_path / "leaderboard.json"
    path.write_text(json.dumps(cells))
    assert "| `baseline` | 12.3 % |" in leaderboard_page.page(path, ROOT)


def test_cli_reference_holds_every_option_of_every_command() -> None:
    import argparse

    import cli_pages

    from agents import cli

    text = "\n".join(cli_pages.pages(Path("/unused"), ROOT).values())
    for name, (main, _) in cli.COMMANDS.items():
        parser = cli_pages.capture_parser(lambda main=main: main(["--help"]))
        assert parser is not None, name
        for action in parser._actions:
            if not isinstance(action, argparse._HelpAction):
                for flag in action.option_strings:
                    assert f"`{flag}" in text, (name, flag)


def test_markdown_tables_in_docstrings_become_list_tables() -> None:
    import api_pages

    lines = ["Intro.", "", "| key | meaning |", "|---|---|", "| ``a|b`` | the ``x`` |", "", "## Section", "",
             "    # a comment in a code block"]
    out = api_pages.markdown_to_rest(lines)
    assert ".. list-table::" in "\n".join(out)
    assert "   * - ``a|b``" in out and "     - the ``x``" in out
    assert ".. rubric:: Section" in out
    assert "    # a comment in a code block" in out
