"""Sphinx extension: write the generated pages into ``docs/site/generated/`` at the start of every build.

The pages come from the code and the committed results, never from a copy:

* ``generated/envs/<id>.md``: one page per registered level (:data:`redundant_avoid_env.LEVELS`), from the env's
  docstring, the level's registration and an env made with ``gymnasium.make`` (:mod:`env_pages`);
* ``generated/include/leaderboard_tables.md``: ``docs/figures/leaderboard.json``, one table per level
  (:mod:`leaderboard_page`), included by ``leaderboard.md``;
* ``generated/cli/*.md``: every command's argparse parser (:mod:`cli_pages`);
* ``generated/api/*.md``: one autodoc page per public module (:mod:`api_pages`).

A file is rewritten only when its text changed, so an incremental build re-reads only what moved.
"""

from __future__ import annotations

from pathlib import Path

from sphinx.application import Sphinx

SITE = Path(__file__).resolve().parents[1]
ROOT = SITE.parents[1]
GENERATED = SITE / "generated"


def write_if_changed(path: Path, text: str) -> bool:
    """Write ``text`` to ``path`` unless it already holds it; True if written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists() and path.read_text(encoding="utf-8") == text:
        return False
    path.write_text(text, encoding="utf-8")
    return True


def generate_all(out: Path = GENERATED) -> list[Path]:
    """Write every generated page under ``out``; returns the files (written or already current)."""
    import api_pages
    import cli_pages
    import env_pages
    import leaderboard_page

    pages: dict[Path, str] = {}
    pages.update(env_pages.pages(out / "envs", ROOT))
    leaderboard = ROOT / "docs" / "figures" / "leaderboard.json"
    pages[out / "include" / "leaderboard_tables.md"] = leaderboard_page.page(leaderboard, ROOT)
    pages.update(cli_pages.pages(out / "cli", ROOT))
    pages.update(api_pages.pages(out / "api"))
    expected = set(pages)
    for stale in out.rglob("*.md") if out.exists() else ():
        if stale not in expected:  # a level or command that no longer exists leaves no orphan page
            stale.unlink()
    for path, text in pages.items():
        write_if_changed(path, text)
    return sorted(pages)


def _on_builder_inited(app: Sphinx) -> None:
    generate_all(Path(app.srcdir) / "generated")


def setup(app: Sphinx) -> dict[str, object]:
    import api_pages

    app.connect("builder-inited", _on_builder_inited)
    api_pages.keep_napoleon_off_attributes(app)
    app.setup_extension("sphinx.ext.autodoc")
    app.add_autodocumenter(api_pages.numba_documenter())
    app.connect("autodoc-process-docstring", api_pages.guard_section_remarks, priority=400)
    app.connect("autodoc-process-docstring", api_pages.process_docstring, priority=600)
    app.connect("missing-reference", api_pages.resolve_short_name)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
