"""The difficulty levels, one short file each (``levelN.py`` derives its :class:`Level` from the one before).

Thresholds: the baseline's mean return over 1000 seeded episodes of the level (seed 123, 50 sub-envs), rounded
down. Adding a level: a ``levelN.py`` and its entry in :data:`LEVELS` below.
"""

from __future__ import annotations

from . import level0, level1, level2, level3, penalized
from .base import MAX_EPISODE_STEPS, REGISTRY_HEADING, Level, register_levels

__all__ = ["LEVELS", "LEVEL_IDS", "MAX_EPISODE_STEPS", "REGISTRY_HEADING", "TRAINING_VARIANTS", "Level",
           "level_of_variant", "register_levels"]

#: The levels by id, registered with Gymnasium on import.
LEVELS: dict[str, Level] = register_levels(level0.LEVEL, level1.LEVEL, level2.LEVEL, level3.LEVEL)
LEVEL_IDS = tuple(LEVELS)
#: Training-reward variants (a level's task under another reward, registered as ids of their own; not levels:
#: nothing is evaluated on them). By id; each is a :class:`Level` whose ``level`` is the level it trains for.
TRAINING_VARIANTS: dict[str, Level] = register_levels(penalized.VARIANT)


def level_of_variant(variant: Level) -> Level:
    """The level a training variant trains for (the one of its ``level`` number): where its policy acts and is
    evaluated, and whose arguments its own extend."""
    return next(level for level in LEVELS.values() if level.level == variant.level)
