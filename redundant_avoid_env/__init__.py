"""redundant-avoid: obstacle avoidance for a kinematically redundant planar arm as a Gymnasium environment.

``import redundant_avoid_env`` registers ``RedundantAvoid-v0``; ``gym.make("redundant_avoid_env:RedundantAvoid-v0")``
works without the import.
"""

from gymnasium.envs.registration import register, registry

from .arm import PlanarArm
from .controller import ControllerConfig, NullSpaceController
from .env import RedundantAvoidEnv
from .scenarios import NAMED_SCENARIOS, SCENARIO_NAMES, Instance, StrictSampling
from .vector_env import RedundantAvoidVectorEnv

__all__ = [
    "ControllerConfig",
    "Instance",
    "NAMED_SCENARIOS",
    "NullSpaceController",
    "PlanarArm",
    "RedundantAvoidEnv",
    "RedundantAvoidVectorEnv",
    "SCENARIO_NAMES",
    "StrictSampling",
]

MAX_EPISODE_STEPS = 200

if "RedundantAvoid-v0" not in registry:
    register(
        id="RedundantAvoid-v0",
        entry_point="redundant_avoid_env.env:RedundantAvoidEnv",
        vector_entry_point="redundant_avoid_env.vector_env:RedundantAvoidVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
        # Gymnasium's PassiveEnvChecker marks its first reset as checked before calling it: if that reset is
        # rejected (a ValueError), every later step raises a TypeError inside the checker. The tests run the full
        # gymnasium.utils.env_checker.check_env instead.
        disable_env_checker=True,
    )
