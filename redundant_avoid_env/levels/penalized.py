"""``RedundantAvoidPenalized-v0``: level 0 under the training reward of the direct learners.

The direct learners (nothing analytic in the loop) train on level 0 with a stronger collision signal than the
level's own reward: ``collision_penalty`` 30 per step in collision (the level: 2), the ``proximity`` cost near the
obstacles (``proximity_penalty`` 1; the level: 0) and the episode ending at the first collision
(``terminate_on_collision``). On the level's own reward, end-effector PPO learned to reach but collided as often as
a straight line to the goal; the SAC and TQC recipes trained on the stronger signal from the start (docs: Training,
"Plain RL"). ``models/level0_ee_ns_tqc_p30`` trained on exactly this reward.

Only the reward and ``terminated`` differ from ``RedundantAvoid-v0``: the same task, starts, goals, tolerance, time
limit and success metric, so a policy trained here is evaluated on ``RedundantAvoid-v0`` (and its numbers stay
comparable). Registered as its own id so that training by id (``rl_zoo3 --env RedundantAvoidPenalized-v0``, or
``"redundant_avoid_env:RedundantAvoidPenalized-v0"`` in any library that makes its envs by id) reproduces the
recipe's env without extra arguments. Not a level: it is not in
:data:`~redundant_avoid_env.levels.LEVELS`, and nothing is evaluated on it.
"""

from . import level0

#: The training reward's arguments, over level 0's.
TRAINING_REWARD = {"collision_penalty": 30.0, "proximity_penalty": 1.0, "terminate_on_collision": True}

#: The analytic controller's mean return under this reward (18.10 over 1000 seeded episodes, seed 123, 50
#: sub-envs, rounded down; it rarely collides, so about level 0's 18.27 on the same episodes).
REWARD_THRESHOLD = 18.0

VARIANT = level0.LEVEL.derive("RedundantAvoidPenalized-v0", 0, REWARD_THRESHOLD, **TRAINING_REWARD)
