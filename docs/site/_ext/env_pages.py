"""One page per registered level, as Gymnasium-Robotics' env pages: a header table (spaces, ``gymnasium.make``),
then the sections of the env's docstring, with this level's own observation layout, reward weights, scenario and
results filled in from the code and ``docs/figures/leaderboard.json``."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import rst_to_myst

ENV_MODULE = "redundant_avoid_env.env"
#: Editorial choice of the GIF shown on a level's page (docs/gifs/); ``docs/gifs/<id>.gif`` wins if it exists.
GIFS = {
    "RedundantAvoid-v0": ("moving_crossing.gif", "the analytic controller passes a moving obstacle"),
    "RedundantAvoidLevel1-v0": ("level1_direct_shield.gif",
                                "direct PPO through the safety shield (models/level1_direct_shield), seed 3"),
    "RedundantAvoidLevel2-v0": ("level2_residual_shield.gif",
                                "residual PPO through the safety shield (models/level2_residual_shield), seed 3"),
}
#: Docstring section -> heading on the page (others keep their own).
HEADINGS = {"Info": "Info keys"}


def slug(env_id: str) -> str:
    return env_id.lower().replace("-", "_")


def _space(space: Any) -> str:
    low, high = float(space.low.min()), float(space.high.max())
    return f"Box({low:g}, {high:g}, {tuple(space.shape)}, {space.dtype})"


def _kwargs(kwargs: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in kwargs.items()) or "none (the env's defaults)"


def _layout_table(layouts: dict[str, Any]) -> str:
    names = list(dict.fromkeys(n for layout in layouts.values() for n in layout.names))
    lines = ["| block | " + " | ".join(f"`{mode}`" for mode in layouts) + " |",
             "|---|" + "---|" * len(layouts)]
    for name in names:
        cells = []
        for layout in layouts.values():
            s = layout.slices.get(name)
            cells.append(f"`{s.start}:{s.stop}` ({s.stop - s.start})" if s else "–")
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    lines.append("| **size** | " + " | ".join(f"**{layout.size}**" for layout in layouts.values()) + " |")
    return "\n".join(lines)


def _results(env_id: str, leaderboard: Path) -> str:
    if not leaderboard.exists():
        return ""
    cells = [c for c in json.loads(leaderboard.read_text()) if c["env_id"] == env_id and "record" in c]
    if not cells:  # a level the leaderboard has not run yet
        return ""
    cells.sort(key=lambda c: (-c["record"]["success_rate"], c["record"]["collision_rate"]))
    lines = ["| policy | success | 95 % CI | collisions |", "|---|---|---|---|"]
    for c in cells[:4]:
        r = c["record"]
        lo, hi = r["success_rate_ci95"]
        lines.append(f"| `{c['policy']}` | {100 * r['success_rate']:.1f} % | [{100 * lo:.1f}, {100 * hi:.1f}] | "
                     f"{100 * r['collision_rate']:.1f} % |")
    episodes = cells[0]["record"]["episodes"] if cells else 0
    return ("The four best policies of the [leaderboard](../../leaderboard.md) on this level "
            f"({episodes} held-out episodes, seed {cells[0]['record']['config']['seed'] if cells else '-'}):\n\n"
            + "\n".join(lines))


def _weights(config: Any) -> str:
    names = [n for n in ("progress_weight", "success_reward", "collision_penalty", "action_penalty",
                         "smoothness_penalty", "proximity_penalty") if hasattr(config, n)]
    if not names:
        return ""
    return ("This level's reward weights (the env's arguments, overridable in `gymnasium.make`): "
            + ", ".join(f"`{n}={getattr(config, n)!r}`" for n in names) + ".")


def _scenarios(level_kwargs: dict[str, Any]) -> str:
    """Every scenario the env takes, from the scenario registry (its name, what it is, what it needs)."""
    from redundant_avoid_env import scenarios

    this = level_kwargs.get("scenario", "random")
    head = (f"This level draws its episodes from `scenario={this!r}`. Every scenario the env takes, by "
            "`gymnasium.make(..., scenario=NAME)` or per episode `env.reset(options={'scenario': NAME})`:")
    if not hasattr(scenarios, "get_scenario"):  # before the scenario registry: names only
        names = ", ".join(f"`{n}`" for n in getattr(scenarios, "ENV_SCENARIO_NAMES", ()))
        return f"{head} {names}."
    lines = ["| scenario | what it is | obstacles | fewest `n_obstacles` |", "|---|---|---|---|"]
    for name in scenarios.scenario_names():
        info = scenarios.get_scenario(name).info()
        kind = "fixed" if info.get("fixed") else "sampled"
        motion = "moving" if info.get("moving") else "static"
        mark = f"**`{name}`** (this level)" if name == this else f"`{name}`"
        description = str(info.get("description", "")).replace("|", "\\|")
        lines.append(f"| {mark} | {description} | {kind}, {motion} | {info.get('min_obstacles', '')} |")
    return head + "\n\n" + "\n".join(lines)


def _level_file(env_id: str) -> tuple[str, str]:
    """The level's own file (``redundant_avoid_env/levels/levelN.py``) and its docstring, if levels are files."""
    import importlib
    import inspect
    import pkgutil

    try:
        levels = importlib.import_module("redundant_avoid_env.levels")
    except ImportError:
        return "", ""
    for info in pkgutil.iter_modules(levels.__path__, prefix="redundant_avoid_env.levels."):
        module = importlib.import_module(info.name)
        level = getattr(module, "LEVEL", None)
        if level is not None and getattr(level, "env_id", None) == env_id:
            return info.name.replace(".", "/") + ".py", inspect.getdoc(module) or ""
    return "", ""


def page(env_id: str, root: Path, site_page: Path) -> str:
    import gymnasium as gym

    import redundant_avoid_env
    from redundant_avoid_env.env import RedundantAvoidEnv

    level = redundant_avoid_env.LEVELS[env_id]
    spec = gym.spec(env_id)
    envs = {mode: gym.make(env_id, action_mode=mode) for mode in ("joint_velocity", "residual")}
    try:
        layouts = {mode: env.unwrapped.observation_layout for mode, env in envs.items()}
        default = envs[spec.kwargs.get("action_mode", "joint_velocity")] if "action_mode" in spec.kwargs \
            else gym.make(env_id)
        action, observation = _space(default.action_space), _space(default.observation_space)
        config = default.unwrapped.config
    finally:
        for env in envs.values():
            env.close()
    intro, sections = rst_to_myst.sections(RedundantAvoidEnv.__doc__ or "")
    convert = lambda text: rst_to_myst.convert(text, ENV_MODULE)  # noqa: E731
    gif_name, caption = GIFS.get(env_id, (None, ""))
    if (root / "docs" / "gifs" / f"{env_id}.gif").exists():
        gif_name, caption = f"{env_id}.gif", env_id
    out = [f"({slug(env_id)})=", f"# {env_id}", ""]
    if gif_name and (root / "docs" / "gifs" / gif_name).exists():
        rel = os.path.relpath(root / "docs" / "gifs" / gif_name, site_page.parent)
        out += [f"```{{figure}} {rel}", ":width: 360px", f":alt: {caption}", "", f"{caption}", "```", ""]
    out += [
        "```{table}", ":class: env-header", "",
        "| | |", "|---|---|",
        f"| Level | {level.level} |",
        f"| Action space | `{action}` |",
        f"| Observation space | `{observation}` (`action_mode=\"residual\"`: "
        f"`{(layouts['residual'].size,)}`) |",
        f"| Registered arguments | `{_kwargs(level.kwargs)}` |",
        f"| `max_episode_steps` | {spec.max_episode_steps} |",
        f"| `reward_threshold` | {spec.reward_threshold} (the analytic controller's mean return, rounded down) |",
        f"| Import | `gymnasium.make(\"{env_id}\")` (after `import redundant_avoid_env`) |",
        "```", "", "## Description", "",
    ]
    level_file, level_doc = _level_file(env_id)
    if level_file:
        out += [f"{convert(level_doc)} The level's file: `{level_file}`.", ""]
    out += [convert(intro), ""]
    results = _results(env_id, root / "docs" / "figures" / "leaderboard.json")
    if results:
        out += ["## Results on this level", "", results, ""]
    for name, body in sections.items():
        out += [f"## {HEADINGS.get(name, name)}", "", convert(body), ""]
        if name == "Observation space":
            out += ["This level's observation, block by block (index range and size), in each action mode "
                    "(`env.unwrapped.observation_layout`):", "", _layout_table(layouts), ""]
        elif name == "Rewards":
            out += [_weights(config), ""]
        elif name == "Starting state":
            out += ["### Scenarios", "", _scenarios(level.kwargs), ""]
    out += ["---", "",
            "*Generated by `docs/site/_ext/env_pages.py` from `redundant_avoid_env.LEVELS`, the docstring of "
            "{py:class}`~redundant_avoid_env.env.RedundantAvoidEnv` and `gymnasium.make` at build time.*", ""]
    return "\n".join(out)


def pages(out: Path, root: Path) -> dict[Path, str]:
    import redundant_avoid_env

    pages = {out / f"{slug(env_id)}.md": page(env_id, root, out / f"{slug(env_id)}.md")
             for env_id in redundant_avoid_env.LEVELS}
    variants = {out / f"{slug(env_id)}.md": variant_page(env_id)
                for env_id in getattr(redundant_avoid_env, "TRAINING_VARIANTS", {})}
    return pages | variants | goal_pages(out)


def variant_page(env_id: str) -> str:
    """A training-reward variant: the header table from ``gymnasium.make`` and its level file's docstring."""
    import importlib
    import inspect

    import gymnasium as gym

    import redundant_avoid_env

    variant = redundant_avoid_env.TRAINING_VARIANTS[env_id]
    level_id = next(i for i, level in redundant_avoid_env.LEVELS.items() if level.level == variant.level)
    module = importlib.import_module(f"redundant_avoid_env.levels.{_variant_module(env_id)}")
    spec = gym.spec(env_id)
    env = gym.make(env_id)
    try:
        action, observation = _space(env.action_space), _space(env.observation_space)
    finally:
        env.close()
    convert = lambda text: rst_to_myst.convert(text, module.__name__)  # noqa: E731
    level_kwargs = redundant_avoid_env.LEVELS[level_id].kwargs
    return "\n".join([
        *_twin_header(env_id, [
            f"| Training-reward variant of | [{level_id}]({slug(level_id)}.md) (its task, time limit and success "
            "metric) |",
            f"| Action space | `{action}` |",
            f"| Observation space | `{observation}` |",
            f"| Registered arguments | `{_kwargs(variant.kwargs)}` (the level's: "
            f"{f'`{_kwargs(level_kwargs)}`' if level_kwargs else 'none'}) |",
            f"| `max_episode_steps` | {spec.max_episode_steps} |",
            f"| `reward_threshold` | {spec.reward_threshold} (the analytic controller's mean return, rounded down) |"]),
        "## Description", "", convert(inspect.getdoc(module) or ""), "",
        "Everything else (spaces, the other reward terms, `info`, arguments, Version History) is that of the level: "
        f"[{level_id}]({slug(level_id)}.md).", "", "---", "",
        "*Generated by `docs/site/_ext/env_pages.py` from `redundant_avoid_env.TRAINING_VARIANTS`, the variant's file "
        f"`redundant_avoid_env/levels/{_variant_module(env_id)}.py` and `gymnasium.make` at build time.*", ""])


def _twin_header(env_id: str, rows: list[str]) -> list[str]:
    """A page's anchor, title and header table: ``rows`` then the import row (a variant's or a twin's page)."""
    return [f"({slug(env_id)})=", f"# {env_id}", "",
            "```{table}", ":class: env-header", "", "| | |", "|---|---|", *rows,
            f"| Import | `gymnasium.make(\"{env_id}\")` (after `import redundant_avoid_env`) |", "```", ""]


def _variant_module(env_id: str) -> str:
    """The file of a training-reward variant: ``RedundantAvoidPenalized-v0`` -> ``penalized``."""
    return env_id.removeprefix("RedundantAvoid").split("-")[0].lower()


def goal_page(goal_id: str, level_id: str) -> str:
    """A goal-conditioned twin (HER): the header table from ``gymnasium.make`` and the goal env's docstrings."""
    import inspect

    import gymnasium as gym

    from redundant_avoid_env import goal_env

    spec = gym.spec(goal_id)
    env = gym.make(goal_id)
    try:
        action = _space(env.action_space)
        observation = ", ".join(f"`{key}`: `{_space(space)}`" for key, space in env.observation_space.spaces.items())
    finally:
        env.close()
    convert = lambda text: rst_to_myst.convert(text, goal_env.__name__)  # noqa: E731
    return "\n".join([
        *_twin_header(goal_id, [
            f"| Goal-conditioned twin of | [{level_id}]({slug(level_id)}.md) (its arguments and time limit) |",
            f"| Action space | `{action}` |",
            f"| Observation space | `Dict`: {observation} |",
            f"| `max_episode_steps` | {spec.max_episode_steps} |",
            f"| `reward_threshold` | {spec.reward_threshold} |"]),
        "## Description", "", convert(inspect.getdoc(goal_env) or ""), "",
        "## The env", "", convert(inspect.getdoc(goal_env.RedundantAvoidGoalEnv) or ""), "",
        "Everything else (spaces of the `observation` entry, rewards, `info`, arguments) is that of the level: "
        f"[{level_id}]({slug(level_id)}.md).", "", "---", "",
        "*Generated by `docs/site/_ext/env_pages.py` from `redundant_avoid_env.goal_env.GOAL_LEVEL_IDS` and "
        "`gymnasium.make` at build time.*", ""])


def goal_pages(out: Path) -> dict[Path, str]:
    try:
        from redundant_avoid_env import goal_env
    except ImportError:
        return {}
    return {out / f"{slug(goal_id)}.md": goal_page(goal_id, level_id)
            for goal_id, level_id, _ in goal_env.GOAL_LEVEL_IDS}
