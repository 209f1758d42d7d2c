"""Level 3, ``RedundantAvoidLevel3-v0``: a slow trap on the route and two slow drifters heading across the routes
(scenario ``drift``, :mod:`redundant_avoid_env.scenarios.drift`): global routing and prediction both needed."""

from . import level2

REWARD_THRESHOLD = -6.0  # -5.37 (baseline success 33.9 %)

LEVEL = level2.LEVEL.derive("RedundantAvoidLevel3-v0", 3, REWARD_THRESHOLD, scenario="drift", n_obstacles=3,
                            obstacle_speed_range=(0.01, 0.03))
