"""Level 1, ``RedundantAvoidLevel1-v0``: level 0 with its obstacle in the way (scenario ``trap``)."""

from . import level0

REWARD_THRESHOLD = 13.0  # 13.07 (baseline success 63.7 %)

LEVEL = level0.LEVEL.derive("RedundantAvoidLevel1-v0", 1, REWARD_THRESHOLD, scenario="trap")
