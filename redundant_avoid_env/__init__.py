"""redundant-avoid: obstacle avoidance for a kinematically redundant planar arm as a Gymnasium environment.

``import redundant_avoid_env`` registers the difficulty levels of :data:`LEVELS` (``RedundantAvoid-v0``,
``RedundantAvoidLevel1-v0``, ``RedundantAvoidLevel2-v0``, ``RedundantAvoidLevel3-v0``; their table is in
:class:`~redundant_avoid_env.env.RedundantAvoidEnv`); ``gym.make("redundant_avoid_env:RedundantAvoid-v0")`` works
without the import. A level's ``reward_threshold`` is the analytic controller's mean return on it.
``RedundantAvoidPenalized-v0`` (:data:`TRAINING_VARIANTS`) is level 0 under the direct learners' training reward.
"""

from .arm import PlanarArm
from .config import EnvConfig
from .controller import ControllerConfig, NullSpaceController
from .env import RedundantAvoidEnv
from .levels import (
    LEVEL_IDS,
    LEVELS,
    MAX_EPISODE_STEPS,
    REGISTRY_HEADING,
    TRAINING_VARIANTS,
    Level,
    level0,
    level1,
    level2,
    level3,
)
from .observation import ObservationLayout
from .scenarios import NAMED_SCENARIOS, SCENARIO_NAMES, Instance, StrictSampling
from .vector_env import RedundantAvoidVectorEnv

__all__ = [
    "ControllerConfig",
    "ENV_ID",
    "EnvConfig",
    "LEVELS",
    "LEVEL_IDS",
    "Level",
    "MAX_EPISODE_STEPS",
    "REGISTRY_HEADING",
    "Instance",
    "NAMED_SCENARIOS",
    "NullSpaceController",
    "ObservationLayout",
    "PlanarArm",
    "RedundantAvoidEnv",
    "RedundantAvoidVectorEnv",
    "SCENARIO_NAMES",
    "StrictSampling",
    "TRAINING_VARIANTS",
]

#: The default env's id (its levels: :data:`LEVEL_IDS`).
ENV_ID = level0.LEVEL.env_id
#: ``spec.reward_threshold`` of ``RedundantAvoid-v0`` and levels 1-3 (each defined in its level file).
REWARD_THRESHOLD = level0.REWARD_THRESHOLD
LEVEL1_REWARD_THRESHOLD = level1.REWARD_THRESHOLD
LEVEL2_REWARD_THRESHOLD = level2.REWARD_THRESHOLD
LEVEL3_REWARD_THRESHOLD = level3.REWARD_THRESHOLD

from .goal_env import register_goal_envs  # noqa: E402 (after the levels, whose twins it registers)

register_goal_envs(LEVELS, REGISTRY_HEADING)
