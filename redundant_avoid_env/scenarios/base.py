"""What a scenario is: the :class:`Instance` an episode starts from, the :class:`Scenario` protocol, and the registry.

A scenario is a registered object, looked up by the name the env's ``scenario`` argument (and ``reset``'s
``options['scenario']``) gives. It says what it needs (``min_obstacles``; whether its obstacles move), checks the
env's settings (:meth:`Scenario.check`) and a reset's (:meth:`Scenario.check_reset`), and samples an instance from
the env's ``np_random`` (:meth:`Scenario.sample`). Nothing outside this package compares scenario names: the envs ask
the registry (:func:`get_scenario`) and the scenario object.

A new scenario is a short module with a subclass of :class:`SampledScenario` (its ``sample``) and one
:func:`register_scenario` line in the package's ``__init__``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from .. import validation
from ..arm import FloatArray, PlanarArm

__all__ = ["Instance", "SampledScenario", "Scenario", "ScenarioSettings", "get_scenario", "register_scenario",
           "scenario_names", "unregister_scenario"]


@dataclass(frozen=True)
class Instance:
    """Initial conditions of one episode. Arrays: ``q0 (n,)``, ``goal (2,)``, ``centers/velocities (K, 2)``,
    ``radii (K,)``."""

    q0: FloatArray
    goal: FloatArray
    centers: FloatArray
    velocities: FloatArray
    radii: FloatArray
    name: str = "custom"

    @property
    def n_obstacles(self) -> int:
        return int(self.radii.shape[0])


class ScenarioSettings(Protocol):
    """The env settings a scenario reads (an :class:`~redundant_avoid_env.config.EnvConfig` is one)."""

    @property
    def arm(self) -> PlanarArm: ...
    @property
    def n_obstacles(self) -> int: ...
    @property
    def obstacle_radius(self) -> float: ...
    @property
    def obstacle_speed_range(self) -> tuple[float, float]: ...
    @property
    def workspace_half_width(self) -> float: ...
    @property
    def sampling(self) -> Any: ...  # the strict protocol's StrictSampling of these settings


Pins = Mapping[str, np.ndarray]


@runtime_checkable
class Scenario(Protocol):
    """A family of episodes, as the env sees it."""

    #: The env's ``scenario`` argument that selects it.
    name: str
    #: The fewest ``n_obstacles`` the env needs for it (0: it also runs obstacle-free).
    min_obstacles: int
    #: Whether its obstacles move (at ``obstacle_speed_range``, or its fixed instance's velocities).
    moving: bool
    #: One line for tables and ``info()``.
    description: str
    #: Whether :meth:`sample_rows` draws compiled (the vector env's batched resets).
    compiled: bool

    @property
    def fixed(self) -> Instance | None:
        """The instance every episode starts from (the report's named scenarios), or ``None`` if sampled."""
        ...

    def obstacle_slots(self, n_obstacles: int) -> int:
        """How many obstacles an episode has in an env of ``n_obstacles`` slots (pinned arrays must match)."""
        ...

    def check(self, settings: ScenarioSettings) -> None:
        """``ValueError`` naming the argument to change if the env's settings cannot run this scenario."""
        ...

    def check_reset(self, settings: ScenarioSettings, pins: Pins, start_pinned: bool) -> None:
        """``ValueError`` if a reset that selects this scenario (``options['scenario']``) cannot run it."""
        ...

    def sample(self, rng: np.random.Generator, settings: ScenarioSettings, pins: Pins) -> tuple[Instance, int]:
        """The next instance from ``rng`` (``pins``: the values ``reset`` fixes, already checked) and how many
        infeasible draws were rejected before it."""
        ...

    def sample_rows(self, addresses: np.ndarray, settings: ScenarioSettings) -> tuple[np.ndarray, ...]:
        """Compiled draws for the vector env, one per row of ``addresses`` (bit-generator addresses), the same
        numbers as :meth:`sample` with no pins: ``(q0, goal, centers, velocities, radii, rejected)``. Called
        only if :attr:`compiled`; else the vector env calls :meth:`sample` row by row."""
        ...

    def info(self) -> dict[str, Any]:
        """Its metadata (name, needs, description) as plain data."""
        ...


@dataclass(frozen=True)
class SampledScenario:
    """The defaults of a :class:`Scenario` whose instances are drawn (subclass it and write :meth:`sample`)."""

    name: str
    description: str = ""
    min_obstacles: int = 1
    moving: bool = False
    #: A subclass with a compiled :meth:`sample_rows` sets this to ``True``.
    compiled: ClassVar[bool] = False

    @property
    def fixed(self) -> Instance | None:
        return None

    def obstacle_slots(self, n_obstacles: int) -> int:
        return n_obstacles

    def check(self, settings: ScenarioSettings) -> None:
        return None

    def check_reset(self, settings: ScenarioSettings, pins: Pins, start_pinned: bool) -> None:
        return None

    def sample(self, rng: np.random.Generator, settings: ScenarioSettings, pins: Pins) -> tuple[Instance, int]:
        raise NotImplementedError(f"scenario {self.name!r} does not say how it samples")

    def sample_rows(self, addresses: np.ndarray, settings: ScenarioSettings) -> tuple[np.ndarray, ...]:
        raise NotImplementedError(f"scenario {self.name!r} has no compiled sampler")

    def info(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "min_obstacles": self.min_obstacles,
                "moving": self.moving, "fixed": self.fixed is not None, "compiled": self.compiled}


# -- the registry -------------------------------------------------------------------------------------------
_REGISTRY: dict[str, Scenario] = {}


def register_scenario(scenario: Scenario, *, replace: bool = False) -> Scenario:
    """Make ``scenario`` selectable by its name (``ValueError`` if the name is taken, unless ``replace``)."""
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must implement the Scenario protocol, got {scenario!r}")
    if not isinstance(scenario.name, str) or not scenario.name:
        raise ValueError(f"a scenario's name must be a non-empty string, got {scenario.name!r}")
    validation.integer_in_range("min_obstacles", scenario.min_obstacles, 0, 8)
    if scenario.name in _REGISTRY and not replace:
        raise ValueError(f"scenario {scenario.name!r} is already registered (pass replace=True to replace it)")
    _REGISTRY[scenario.name] = scenario
    return scenario


def unregister_scenario(name: str) -> None:
    """Forget the scenario ``name`` (``ValueError`` if it is not registered)."""
    get_scenario(name)
    del _REGISTRY[name]


def scenario_names() -> tuple[str, ...]:
    """The registered scenario names, in registration order."""
    return tuple(_REGISTRY)


def get_scenario(name: Any, parameter: str = "scenario") -> Scenario:
    """The scenario registered as ``name``, or a ``ValueError`` naming ``parameter`` and the allowed names."""
    if isinstance(name, str) and name in _REGISTRY:
        return _REGISTRY[name]
    raise ValueError(f"{parameter} must be one of {scenario_names()}, got {name!r}")
