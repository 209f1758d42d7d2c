"""Episode instances and the registered scenarios.

An :class:`Instance` fixes everything an episode starts from: initial joints, goal and obstacles (centre,
velocity per step, radius). A scenario (:class:`Scenario`, :mod:`.base`) is a registered object that samples
instances from a :class:`numpy.random.Generator` (in the env: Gymnasium's ``np_random``); the env's ``scenario``
argument names one (:func:`get_scenario`, :func:`scenario_names`). One module per family:

* :mod:`.report` — the report's named scenarios (:data:`NAMED_SCENARIOS`: ``free``, ``arm_blocked``, ``on_path``,
  ``moving``, ``moving_crossing``, ``failure``) and ``random_report``, Table 1 as the report ran it;
* :mod:`.strict` — ``random``: the same distributions, continuous, only feasible instances kept
  (:func:`is_feasible`), optionally moving obstacles; the rejected share is counted;
* :mod:`.trap` — ``trap`` / ``trap_moving``: obstacles *in the way* (difficulty level 1, :class:`TrapSampling`);
* :mod:`.crowded` — ``crowded``: every obstacle in the way, all moving (level 2);
* :mod:`.drift` — ``drift``: a slow trap on the route and slow drifters across the routes (level 3).

Adding a scenario: a module with a :class:`SampledScenario` subclass and one line in the registration below.
"""

from __future__ import annotations

from .base import (
    Instance,
    SampledScenario,
    Scenario,
    ScenarioSettings,
    get_scenario,
    register_scenario,
    scenario_names,
    unregister_scenario,
)
from .crowded import (
    CROWDED,
    CROWDED_MIN_OBSTACLES,
    CROWDED_SPEED_RANGE,
    CROWDED_START_CLEARANCE,
    crowded_sampling,
    sample_crowded_instance,
)
from .drift import DRIFT, DRIFT_SPEED_RANGE, DriftSampling, sample_drift_instance
from .report import (
    NAMED_SCENARIOS,
    RANDOM_REPORT,
    REPORT_COLLISION_DISTANCE,
    REPORT_FRAMES,
    REPORT_GOAL,
    REPORT_OBSTACLE_RADIUS,
    REPORT_Q0_DEGREES,
    REPORT_TRIGGER_DISTANCE,
    named_scenario_objects,
    sample_report_instance,
    sample_report_instances,
)
from .strict import (
    RANDOM,
    RANDOM_FRAMES,
    StrictSampling,
    _is_feasible_one,
    bit_generator_addresses,
    is_feasible,
    sample_strict_arrays,
    sample_strict_instance,
    strict_params,
)
from .trap import TRAP, TRAP_MOVING, TRAP_PLACEMENTS, TrapSampling, sample_trap_instance

__all__ = [
    "CROWDED_MIN_OBSTACLES", "CROWDED_SPEED_RANGE", "CROWDED_START_CLEARANCE", "DRIFT_SPEED_RANGE", "DriftSampling",
    "ENV_SCENARIO_NAMES", "Instance",
    "NAMED_SCENARIOS", "RANDOM_FRAMES", "REPORT_COLLISION_DISTANCE", "REPORT_FRAMES", "REPORT_GOAL",
    "REPORT_OBSTACLE_RADIUS", "REPORT_Q0_DEGREES", "REPORT_TRIGGER_DISTANCE", "SCENARIO_NAMES", "SampledScenario",
    "Scenario", "ScenarioSettings", "StrictSampling", "TRAP_PLACEMENTS", "TrapSampling", "_is_feasible_one",
    "bit_generator_addresses", "crowded_sampling", "get_scenario", "is_feasible", "named_scenario",
    "register_scenario", "sample_crowded_instance", "sample_drift_instance", "sample_report_instance",
    "sample_report_instances",
    "sample_strict_arrays", "sample_strict_instance", "sample_trap_instance", "scenario_names", "strict_params",
    "unregister_scenario",
]

# The registration, in the order the env's error messages list the names.
for _scenario in named_scenario_objects():
    register_scenario(_scenario)
register_scenario(RANDOM)
register_scenario(RANDOM_REPORT)
register_scenario(TRAP)
register_scenario(TRAP_MOVING)
register_scenario(CROWDED)
register_scenario(DRIFT)

#: The report's scenarios and ``random`` (the choices of the evaluation and training command lines).
SCENARIO_NAMES = (*NAMED_SCENARIOS, RANDOM.name)
#: The scenarios registered by the package (the env accepts these and any registered later).
ENV_SCENARIO_NAMES = scenario_names()


def named_scenario(name: str) -> Instance:
    """One of the report's scenarios by name (see the module table)."""
    try:
        return NAMED_SCENARIOS[name]
    except KeyError:
        raise ValueError(f"scenario must be one of {SCENARIO_NAMES}, got {name!r}") from None
