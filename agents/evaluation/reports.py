"""Writers of the evaluation reports: Markdown tables (the report's Table 1, our metrics, named scenarios, a
comparison of policies), strict JSON, and the Wilson 95 % interval every success rate carries."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from redundant_avoid_env.evaluation import EpisodeResults
from redundant_avoid_env.validation import dumps_json, json_safe  # one strict-JSON rule for every writer

__all__ = [
    "REPORT_TABLE1",
    "bar_chart",
    "policy_colours",
    "TABLE_ROWS",
    "json_safe",
    "markdown_comparison",
    "markdown_metrics",
    "markdown_scenarios",
    "markdown_table1",
    "wilson_interval",
    "write_text",
]

#: Table 1 of the report (5000 runs, alpha 1.5, 200 frames): (count, percent) in the report's row order.
REPORT_TABLE1 = {
    "collision_and_not_reached": (288, 5.76),
    "collision_and_reached": (332, 6.64),
    "no_collision_and_not_reached": (376, 7.52),
    "success": (4004, 80.08),
}
TABLE_ROWS = (
    ("collision_and_not_reached", "True", "True", "Goal out of reach / ran out of frames"),
    ("collision_and_reached", "True", "False", "Low alpha value"),
    ("no_collision_and_not_reached", "False", "True", "Failure scenario"),
    ("success", "False", "False", "Success!"),
)
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % for the default ``z``); ``(0, 1)`` for ``n = 0``."""
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # At 0 or n successes the bound is exactly 0 or 1 (rounding would leave 1e-17 off).
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def rate_intervals(summary: dict[str, Any]) -> dict[str, list[float]]:
    """``{"success_rate_ci95": [lo, hi], "collision_rate_ci95": [lo, hi]}`` from a summary's table."""
    n, table = summary["episodes"], summary["table"]
    collided = table["collision_and_not_reached"] + table["collision_and_reached"]
    return {"success_rate_ci95": list(wilson_interval(table["success"], n)),
            "collision_rate_ci95": list(wilson_interval(collided, n))}


def to_json(value: Any) -> str:
    """Strict JSON text (non-finite numbers as ``null``), indented."""
    return dumps_json(value, indent=2) + "\n"


def write_text(path: Path | None, text: str) -> None:
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text if text.endswith("\n") else text + "\n")


def _fmt(value: object, digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}f}" if np.isfinite(value) else ("n/a" if np.isnan(value) else "inf")
    return str(value)


def _interval(ci: list[float] | tuple[float, float], scale: float = 1.0, digits: int = 4) -> str:
    return f"[{scale * ci[0]:.{digits}f}, {scale * ci[1]:.{digits}f}]"


def markdown_table1(summary: dict[str, Any], with_report: bool) -> list[str]:
    n = summary["episodes"]
    table = summary["table"]
    head = "| collision | EE didn't reach goal | meaning | ours | ours % |"
    rule = "|---|---|---|---:|---:|"
    if with_report:
        head += " report | report % |"
        rule += "---:|---:|"
    lines = [head, rule]
    for key, collision, not_reached, meaning in TABLE_ROWS:
        row = f"| {collision} | {not_reached} | {meaning} | {table[key]} | {100 * table[key] / n:.2f} % |"
        if with_report:
            count, percent = REPORT_TABLE1[key]
            row += f" {count} | {percent:.2f} % |"
        lines.append(row)
    total = f"| **Total** | | | {n} | 100.00 % |"
    lines.append(total + (" 5000 | 100.00 % |" if with_report else ""))
    return lines


def markdown_metrics(summary: dict[str, Any]) -> list[str]:
    ci = rate_intervals(summary)
    return [
        "| success rate | success 95 % CI (Wilson) | collision rate | collision 95 % CI (Wilson) | not reached rate "
        "| mean min clearance | mean steps to goal | mean EE path length | joint-velocity smoothness (RMS Δq̇) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        f"| {summary['success_rate']:.4f} | {_interval(ci['success_rate_ci95'])} | {summary['collision_rate']:.4f} "
        f"| {_interval(ci['collision_rate_ci95'])} | {summary['not_reached_rate']:.4f} "
        f"| {_fmt(summary['mean_min_clearance'])} | {_fmt(summary['mean_steps_to_goal'], 1)} "
        f"| {_fmt(summary['mean_path_length'])} | {_fmt(summary['mean_smoothness'], 4)} |",
    ]


def markdown_scenarios(rows: dict[str, EpisodeResults]) -> list[str]:
    lines = [
        "| scenario | success | collided | reached | min clearance | steps to goal | final distance "
        "| EE path length | smoothness |",
        "|---|:-:|:-:|:-:|---:|---:|---:|---:|---:|",
    ]
    for name, r in rows.items():
        steps = int(r.steps_to_goal[0])
        lines.append(
            f"| {name} | {bool(r.success[0])} | {bool(r.collided[0])} | {bool(r.reached[0])} "
            f"| {_fmt(float(r.min_clearance[0]))} | {steps if steps >= 0 else 'n/a'} "
            f"| {_fmt(float(r.final_distance[0]))} | {_fmt(float(r.path_length[0]))} "
            f"| {_fmt(float(r.smoothness[0]), 4)} |"
        )
    return lines


def markdown_comparison(rows: dict[str, dict[str, Any]]) -> str:
    """Policies side by side (``{policy: summary record}``): rates in %, success and collision with Wilson 95 %."""
    lines = [
        "| policy | episodes | success | success 95 % CI | collision | collision 95 % CI | timeout "
        "| mean min clearance | mean steps to goal | mean EE path | smoothness (RMS Δq̇) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for policy, r in rows.items():
        ci = rate_intervals(r)
        lines.append(
            f"| {policy} | {r['episodes']} | {100 * r['success_rate']:.2f} % "
            f"| {_interval(ci['success_rate_ci95'], 100, 2)} % | {100 * r['collision_rate']:.2f} % "
            f"| {_interval(ci['collision_rate_ci95'], 100, 2)} % "
            f"| {100 * r['not_reached_rate']:.2f} % | {_fmt(r['mean_min_clearance'])} "
            f"| {_fmt(r['mean_steps_to_goal'], 1)} | {_fmt(r['mean_path_length'], 2)} "
            f"| {_fmt(r['mean_smoothness'], 4)} |"
        )
    return "\n".join(lines)


def policy_colours(n: int) -> np.ndarray:
    """``(n, 4)`` RGBA colours, one per policy and distinct up to 60: tab10 up to 10 policies, tab20 up to 20, then
    tab20, tab20b and tab20c in turn (the leaderboard's level-1 figure has 22 policies; with tab20 alone two pairs
    shared a colour and the legend was ambiguous). Beyond 60 they repeat."""
    import matplotlib.pyplot as plt

    if n <= 20:
        palette = plt.get_cmap("tab10" if n <= 10 else "tab20")
        return palette(np.arange(n) % palette.N)
    table = np.concatenate([plt.get_cmap(name)(np.arange(20)) for name in ("tab20", "tab20b", "tab20c")])
    return table[np.arange(n) % len(table)]


def bar_chart(rows: dict[str, dict], path: Path, title: str) -> None:
    """Success and collisions in separate panels, one bar per policy (a colour each, all in the legend) with its
    Wilson 95 % interval as error bar and its value printed beside it, on linear axes. Where the leading policies
    are within a few points of each other while others are far below (the default env: 99.2 vs 99.7 %), a third
    panel zooms on the leaders' success and collisions, so the differences that matter stay visible."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # Records written before the intervals were stored: computed from their counts.
    rows = {name: ({**rate_intervals(r), **r} if "table" in r else r) for name, r in rows.items()}
    names = list(rows)
    labels = [Path(name).name or name for name in names]
    colours = policy_colours(len(names))

    def column(key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        values = np.array([100 * rows[name][key] for name in names])
        intervals = [rows[name].get(f"{key}_ci95") for name in names]
        lo = np.array([100 * c[0] if c else v for c, v in zip(intervals, values, strict=True)])
        hi = np.array([100 * c[1] if c else v for c, v in zip(intervals, values, strict=True)])
        return values, lo, hi

    success = column("success_rate")
    leaders = success[0] >= success[0].max() - 5
    zoom = bool(leaders.sum() >= 2 and (~leaders).any() and success[0].max() - success[0].min() > 20)
    panels = [("success_rate", "success", np.ones(len(names), bool), None),
              ("collision_rate", "collisions", np.ones(len(names), bool), None)]
    if zoom:
        panels.append(("success_rate", "success, leaders zoomed", leaders, None))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 1.6 + 0.45 * len(names)))
    y = np.arange(len(names))[::-1]
    for ax, (key, label, shown, _) in zip(axes, panels, strict=True):
        values, lo, hi = column(key)
        v, lo_s, hi_s = values[shown], lo[shown], hi[shown]
        ax.barh(y[shown], v, color=colours[shown], xerr=np.vstack((v - lo_s, hi_s - v)), capsize=3,
                error_kw={"elinewidth": 1})
        if key == "success_rate":
            left = max(0.0, float(np.floor(lo_s.min())) - 1.0) if label.endswith("zoomed") else 0.0
            right = 100.0 + 0.12 * (100.0 - left)
        else:
            left, right = 0.0, float(hi_s.max()) * 1.25 + 0.5
        ax.set_xlim(left, right)
        for yi, value, h in zip(y[shown], v, hi_s, strict=True):
            ax.text(h + 0.01 * (right - left), yi, f"{value:.1f} %" if right - left > 5 else f"{value:.2f} %",
                    va="center", fontsize=8)
        ax.set_yticks(y[shown], [lab for lab, s in zip(labels, shown, strict=True) if s], fontsize=9)
        ax.set_ylim(-0.6, len(names) - 0.4)
        ax.set_xlabel(f"{label.split(',')[0]}, % of episodes (bars: Wilson 95 % interval)", fontsize=9)
        ax.set_title(label, fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colours]
    fig.legend(handles, labels, loc="lower center", ncols=min(len(names), 6), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.08, 1, 0.95))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
