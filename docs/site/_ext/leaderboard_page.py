"""The leaderboard page from ``docs/figures/leaderboard.json`` (written by ``scripts/leaderboard.py``): one table
per level, best first, only the policies that run on that level (a cell with an ``error`` is left out and named
once below its level's table)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

#: The page that includes these tables (links and images are relative to it).
SITE_PAGE = Path(__file__).resolve().parents[1] / "leaderboard.md"


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _ci(pair: list[float]) -> str:
    return f"[{100 * pair[0]:.1f}, {100 * pair[1]:.1f}]"


def _us(cell: dict[str, Any]) -> str:
    seconds = cell.get("policy_seconds_per_step")
    return "" if seconds is None else f"{1e6 * seconds:.1f}"


def _policy(name: str) -> str:
    if name.startswith("models/"):
        return f"[`{name}`](models.md)"
    return f"`{name}`"


def level_table(cells: list[dict[str, Any]]) -> str:
    ran = sorted((c for c in cells if "record" in c),
                 key=lambda c: (-c["record"]["success_rate"], c["record"]["collision_rate"]))
    lines = ["```{table}", ":class: leaderboard", "",
             "| policy | success | 95 % CI | collisions | 95 % CI | mean steps to goal | policy µs / step |",
             "|---|---|---|---|---|---|---|"]
    for c in ran:
        r = c["record"]
        steps = r.get("mean_steps_to_goal")
        lines.append(f"| {_policy(c['policy'])} | {_pct(r['success_rate'])} | {_ci(r['success_rate_ci95'])} | "
                     f"{_pct(r['collision_rate'])} | {_ci(r['collision_rate_ci95'])} | "
                     f"{'' if steps is None else f'{steps:.1f}'} | {_us(c)} |")
    return "\n".join([*lines, "```"])


def page(path: Path, root: Path) -> str:
    import redundant_avoid_env

    cells = json.loads(path.read_text()) if path.exists() else []
    out = []
    for env_id, level in redundant_avoid_env.LEVELS.items():
        mine = [c for c in cells if c["env_id"] == env_id]
        if not mine:
            continue
        first = next((c["record"] for c in mine if "record" in c), None)
        heading = f"Level {level.level}: `{env_id}`"
        out += [f"## {heading}", ""]
        if first is not None:
            out += [f"{first['episodes']} held-out episodes per policy, seed {first['config']['seed']}, "
                    f"{first['config'].get('n_envs', '?')} sub-envs; the level's page: "
                    f"[{env_id}](generated/envs/{env_id.lower().replace('-', '_')}.md).", ""]
        out += [level_table(mine), ""]
        skipped = [c for c in mine if "record" not in c]
        if skipped:
            reasons = sorted({c["error"] for c in skipped})
            out += ["Not run on this level: " + "; ".join(
                ", ".join(f"`{c['policy']}`" for c in skipped if c["error"] == reason) + f" ({reason})"
                for reason in reasons) + ".", ""]
        figure = root / "docs" / "figures" / f"leaderboard_level{level.level}.png"
        if figure.exists():
            out += [f"![leaderboard, level {level.level}]({os.path.relpath(figure, SITE_PAGE.parent)})", ""]
    return "\n".join(out)
