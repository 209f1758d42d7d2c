"""redundant-avoid: obstacle avoidance for a kinematically redundant planar arm as a Gymnasium environment.

``import redundant_avoid_env`` registers the difficulty levels of :data:`LEVELS` (``RedundantAvoid-v0``,
``RedundantAvoidLevel1-v0``, ``RedundantAvoidLevel2-v0``; their table is in
:class:`~redundant_avoid_env.env.RedundantAvoidEnv`); ``gym.make("redundant_avoid_env:RedundantAvoid-v0")`` works
without the import. A level's ``reward_threshold`` is the analytic controller's mean return on it.
"""

from dataclasses import dataclass
from typing import Any

from gymnasium.envs.registration import register, registry

from .arm import PlanarArm
from .config import EnvConfig
from .controller import ControllerConfig, NullSpaceController
from .env import RedundantAvoidEnv
from .observation import ObservationLayout
from .scenarios import NAMED_SCENARIOS, SCENARIO_NAMES, Instance, StrictSampling
from .vector_env import RedundantAvoidVectorEnv

__all__ = [
    "ControllerConfig",
    "EnvConfig",
    "LEVELS",
    "LEVEL_IDS",
    "Level",
    "Instance",
    "NAMED_SCENARIOS",
    "NullSpaceController",
    "ObservationLayout",
    "PlanarArm",
    "RedundantAvoidEnv",
    "RedundantAvoidVectorEnv",
    "SCENARIO_NAMES",
    "StrictSampling",
]

MAX_EPISODE_STEPS = 200
#: ``spec.reward_threshold``: the analytic controller's mean return on the default env (18.2 over 10 000 seeded
#: episodes, seed 123; 18.1 over 5000, seed 0), so a policy above it does as well as the baseline.
REWARD_THRESHOLD = 18.0
#: Level 1's and level 2's thresholds (see :data:`LEVELS`).
LEVEL1_REWARD_THRESHOLD = 13.0  # 13.07 (baseline success 63.7 %)
LEVEL2_REWARD_THRESHOLD = 12.0  # 12.68 (baseline success 60.6 %)
LEVEL3_REWARD_THRESHOLD = -6.0  # -5.37 (baseline success 33.9 %)
#: The heading ``gymnasium.pprint_registry()`` lists this package's envs under.
REGISTRY_HEADING = "redundant_avoid_env"



@dataclass(frozen=True)
class Level:
    """A registered difficulty level: its id, env arguments, episode length and reward threshold."""

    env_id: str
    level: int
    kwargs: dict[str, Any]
    max_episode_steps: int
    reward_threshold: float


#: The difficulty levels. Thresholds: the baseline's mean return over 1000 seeded episodes (seed 123, 50 sub-envs),
#: rounded down.
LEVELS: dict[str, Level] = {
    level.env_id: level
    for level in (
        Level("RedundantAvoid-v0", 0, {}, MAX_EPISODE_STEPS, REWARD_THRESHOLD),
        Level("RedundantAvoidLevel1-v0", 1, {"scenario": "trap"}, MAX_EPISODE_STEPS, LEVEL1_REWARD_THRESHOLD),
        Level("RedundantAvoidLevel2-v0", 2, {"scenario": "crowded", "n_obstacles": 5,
                                             "obstacle_speed_range": (0.05, 0.3), "base_keepout": 2.0},
              MAX_EPISODE_STEPS, LEVEL2_REWARD_THRESHOLD),
        Level("RedundantAvoidLevel3-v0", 3, {"scenario": "drift", "n_obstacles": 3,
                                             "obstacle_speed_range": (0.01, 0.03), "base_keepout": 2.0},
              MAX_EPISODE_STEPS, LEVEL3_REWARD_THRESHOLD),
    )
}
LEVEL_IDS = tuple(LEVELS)

for _level in LEVELS.values():
    if _level.env_id not in registry:
        register(
            id=_level.env_id,
            entry_point="redundant_avoid_env.env:RedundantAvoidEnv",
            vector_entry_point="redundant_avoid_env.vector_env:RedundantAvoidVectorEnv",
            max_episode_steps=_level.max_episode_steps,
            reward_threshold=_level.reward_threshold,
            kwargs=dict(_level.kwargs),
            # Gymnasium's PassiveEnvChecker marks its first reset as checked before calling it: if that reset is
            # rejected (a ValueError), every later step raises a TypeError inside the checker. The tests run the
            # full gymnasium.utils.env_checker.check_env instead.
            disable_env_checker=True,
        )
        # pprint_registry() heads a spec's group with its namespace, else with a guess from the entry point ("env"
        # here). A namespaced id ("redundant_avoid_env/RedundantAvoid-v0") would rename the id every user and model
        # config holds, so only the heading is set; lookups go by the id string and are unaffected.
        registry[_level.env_id].namespace = REGISTRY_HEADING
