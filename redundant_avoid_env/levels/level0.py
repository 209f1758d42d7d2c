"""Level 0, ``RedundantAvoid-v0``: the default env (scenario ``random``: one feasible instance, a moving obstacle)."""

from .base import Level

#: The analytic controller's mean return on the default env (18.2 over 10 000 seeded episodes, seed 123; 18.1 over
#: 5000, seed 0), so a policy above it does as well as the baseline.
REWARD_THRESHOLD = 18.0

LEVEL = Level("RedundantAvoid-v0", 0, {}, reward_threshold=REWARD_THRESHOLD)
