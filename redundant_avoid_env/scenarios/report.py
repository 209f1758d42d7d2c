"""The report's scenarios: its six named episodes and Table 1's random distribution (``random_report``).

Named scenarios (``free``, ``arm_blocked``, ``on_path``, ``moving``, ``moving_crossing``, ``failure``) reproduce the
values of the report's notebook: six links of 2.0, ``q0 = (60, 0, 0, −30, 0, −30)°``, goal (2.5, −7.5), obstacle
diameter 1.0, 100 frames. ``random_report`` is Table 1 as the report ran it (integer-degree joints,
``randint(−100, 100)/10`` goal and centre, a static obstacle), every instance kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validation
from ..arm import PlanarArm
from .base import Instance, Pins, SampledScenario, ScenarioSettings

REPORT_Q0_DEGREES = (60.0, 0.0, 0.0, -30.0, 0.0, -30.0)
REPORT_GOAL = (2.5, -7.5)
REPORT_OBSTACLE_RADIUS = 0.5
REPORT_FRAMES = 100
#: Table 1's collision test: a joint or link midpoint within this distance of the obstacle centre.
REPORT_COLLISION_DISTANCE = 1.0
#: Table 1's avoidance trigger: a checked point within this distance of the centre (1.2 × diameter).
REPORT_TRIGGER_DISTANCE = 1.2


def _report_instance(name: str, goal: tuple[float, float], center: tuple[float, float],
                     velocity: tuple[float, float] = (0.0, 0.0)) -> Instance:
    return Instance(
        q0=np.deg2rad(np.array(REPORT_Q0_DEGREES)),
        goal=np.array(goal, dtype=np.float64),
        centers=np.array([center], dtype=np.float64),
        velocities=np.array([velocity], dtype=np.float64),
        radii=np.array([REPORT_OBSTACLE_RADIUS]),
        name=name,
    )


NAMED_SCENARIOS: dict[str, Instance] = {
    "free": _report_instance("free", REPORT_GOAL, (20.0, 20.0)),
    "arm_blocked": _report_instance("arm_blocked", REPORT_GOAL, (0.0, -2.5)),
    "on_path": _report_instance("on_path", REPORT_GOAL, (2.0, -5.0)),
    "moving": _report_instance("moving", REPORT_GOAL, (-2.5, -5.0), (-0.06, 0.12)),
    "moving_crossing": _report_instance("moving_crossing", REPORT_GOAL, (7.5, -2.5), (-0.12, -0.12)),
    "failure": _report_instance("failure", (7.5, 5.0), (0.0, 2.5)),
}


def named_arm_message(name: str, n_joints: int) -> str:
    """Why a named scenario (the report's start of its own arm) cannot start an arm of ``n_joints``."""
    return (f"scenario {name!r} starts the report's {NAMED_SCENARIOS[name].q0.size}-joint arm, but "
            f"link_lengths has {n_joints} links: use scenario 'random' or 'random_report', or pin "
            f"options['q0'] at reset")


@dataclass(frozen=True)
class NamedScenario(SampledScenario):
    """One of the report's episodes: the same :class:`Instance` every time (no draw)."""

    instance: Instance | None = None

    @property
    def fixed(self) -> Instance | None:
        return self.instance

    def obstacle_slots(self, n_obstacles: int) -> int:
        return self._instance.n_obstacles

    @property
    def _instance(self) -> Instance:
        assert self.instance is not None
        return self.instance

    def _arm_problem(self, arm: PlanarArm, start_pinned: bool) -> str | None:
        # The report's six-link arm: goals up to 7.5 per coordinate from the base.
        wrong_joints = arm.n_joints != validation.NAMED_SCENARIO_JOINTS and not start_pinned
        if wrong_joints or arm.reach < validation.NAMED_SCENARIO_MIN_REACH:
            return (f"the named scenario {self.name!r} is the report's six-link arm: it needs link_lengths of "
                    f"{validation.NAMED_SCENARIO_JOINTS} entries with a reach >= "
                    f"{validation.NAMED_SCENARIO_MIN_REACH}, got {arm.n_joints} links with reach {arm.reach:g}")
        return None

    def check(self, settings: ScenarioSettings) -> None:
        arm = settings.arm
        if self._instance.q0.size != arm.n_joints:
            raise ValueError(named_arm_message(self.name, arm.n_joints))
        problem = self._arm_problem(arm, start_pinned=False)
        if problem is not None:
            raise ValueError(f"scenario={self.name!r} with link_lengths={arm.link_lengths.tolist()}: {problem}")
        instance = self._instance
        validation.check_moving_obstacles_in_box(instance.centers, instance.velocities, instance.radii,
                                                 settings.workspace_half_width, f"scenario={self.name!r}")

    def check_reset(self, settings: ScenarioSettings, pins: Pins, start_pinned: bool) -> None:
        if not start_pinned and self._instance.q0.shape != (settings.arm.n_joints,):
            message = named_arm_message(self.name, settings.arm.n_joints)
            raise ValueError(f"options['scenario']={self.name!r}: {message}")
        # A pinned start may put a named scenario on another arm; its goal must still be within reach.
        problem = self._arm_problem(settings.arm, start_pinned)
        if problem is not None:
            raise ValueError(f"options['scenario']={self.name!r}: {problem}")

    def sample(self, rng: np.random.Generator, settings: ScenarioSettings, pins: Pins) -> tuple[Instance, int]:
        return self._instance, 0


def named_scenario_objects() -> tuple[NamedScenario, ...]:
    """The report's named scenarios as registrable objects, in the report's order."""
    return tuple(NamedScenario(name, f"the report's {name!r} episode", min_obstacles=1,
                               moving=bool(np.any(instance.velocities != 0.0)), instance=instance)
                 for name, instance in NAMED_SCENARIOS.items())


def sample_report_instances(rng: np.random.Generator, n_episodes: int, n_joints: int = 6, *,
                            angle_entries: int | None = None, inclusive_randint: bool = False) -> Instance:
    """``n_episodes`` Table-1 instances, batched (``q0 (E, n)``, ``goal (E, 2)``, ``centers (E, 1, 2)`` …).

    The obstacle is given radius :data:`REPORT_COLLISION_DISTANCE`, so that a (segment) clearance below 0 is the
    report's collision and its trigger is a clearance of ``1.2 - 1.0``. Readings of the report's notebook (for
    ``scripts/report_fidelity.py``): ``angle_entries`` angles drawn per instance, of which the first ``n_joints``
    are used (the notebook's fictitious 7th entry); ``inclusive_randint``: coordinates ``randint(-100, 100)`` with
    100 included (Python's ``random.randint``), instead of numpy's exclusive upper bound.
    """
    entries = n_joints if angle_entries is None else int(angle_entries)
    if entries < n_joints:
        raise ValueError(f"angle_entries must be >= n_joints ({n_joints}), got {angle_entries!r}")
    high = 101 if inclusive_randint else 100
    q0 = np.deg2rad(rng.integers(-180, 180, size=(n_episodes, entries)).astype(np.float64))[:, :n_joints].copy()
    goal = rng.integers(-100, high, size=(n_episodes, 2)) / 10.0
    centers = (rng.integers(-100, high, size=(n_episodes, 1, 2)) / 10.0).astype(np.float64)
    return Instance(q0, goal, centers, np.zeros_like(centers), np.full((n_episodes, 1), REPORT_COLLISION_DISTANCE),
                    name="random-report")


def sample_report_instance(rng: np.random.Generator, n_joints: int = 6) -> Instance:
    """One Table-1 instance (unbatched), for the env's ``random_report`` scenario: the report's distribution,
    kept whatever it is (goal possibly out of reach, start possibly in collision, obstacle possibly on the base)."""
    q0 = np.deg2rad(rng.integers(-180, 180, size=n_joints).astype(np.float64))
    goal = rng.integers(-100, 100, size=2) / 10.0
    center = rng.integers(-100, 100, size=(1, 2)) / 10.0
    return Instance(q0, goal, center, np.zeros((1, 2)), np.array([REPORT_COLLISION_DISTANCE]), name="random_report")


@dataclass(frozen=True)
class ReportRandomScenario(SampledScenario):
    """``random_report``: Table 1's distribution, unfiltered, one static obstacle."""

    def obstacle_slots(self, n_obstacles: int) -> int:
        return 1

    def sample(self, rng: np.random.Generator, settings: ScenarioSettings, pins: Pins) -> tuple[Instance, int]:
        return sample_report_instance(rng, settings.arm.n_joints), 0


RANDOM_REPORT = ReportRandomScenario("random_report", "Table 1's distribution as the report ran it, unfiltered")
