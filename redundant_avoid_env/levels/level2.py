"""Level 2, ``RedundantAvoidLevel2-v0``: level 1 crowded (five obstacles in the way, all moving, a wider base
keep-out)."""

from . import level1

REWARD_THRESHOLD = 12.0  # 12.68 (baseline success 60.6 %)

LEVEL = level1.LEVEL.derive("RedundantAvoidLevel2-v0", 2, REWARD_THRESHOLD, scenario="crowded", n_obstacles=5,
                            obstacle_speed_range=(0.05, 0.3), base_keepout=2.0)
