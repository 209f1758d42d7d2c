"""redundant-avoid: obstacle avoidance for a kinematically redundant planar arm as a Gymnasium environment.

``import redundant_avoid_env`` registers ``RedundantAvoid-v0``; ``gym.make("redundant_avoid_env:RedundantAvoid-v0")``
works without the import.
"""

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
#: The heading ``gymnasium.pprint_registry()`` lists this package's envs under.
REGISTRY_HEADING = "redundant_avoid_env"

if "RedundantAvoid-v0" not in registry:
    register(
        id="RedundantAvoid-v0",
        entry_point="redundant_avoid_env.env:RedundantAvoidEnv",
        vector_entry_point="redundant_avoid_env.vector_env:RedundantAvoidVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
        reward_threshold=REWARD_THRESHOLD,
        # Gymnasium's PassiveEnvChecker marks its first reset as checked before calling it: if that reset is
        # rejected (a ValueError), every later step raises a TypeError inside the checker. The tests run the full
        # gymnasium.utils.env_checker.check_env instead.
        disable_env_checker=True,
    )
    # pprint_registry() heads a spec's group with its namespace, else with a guess from the entry point ("env" here).
    # A namespaced id ("redundant_avoid_env/RedundantAvoid-v0") would rename the id every user and model config
    # holds, so only the heading is set; lookups go by the id string and are unaffected.
    registry["RedundantAvoid-v0"].namespace = REGISTRY_HEADING
