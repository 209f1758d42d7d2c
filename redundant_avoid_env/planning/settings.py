"""The planner's settings: :class:`PlannerConfig`, the oracle's budget :data:`CERTIFY_CONFIG` and the fixed
strides of the initialisation and the early stop."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from .. import validation

__all__ = ["PlannerConfig", "CERTIFY_CONFIG", "IK_TRACK_STRIDE", "EARLY_STOP_EVERY"]


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of :func:`plan_trajectory` (lengths in world units, times in env steps).

    | field | meaning | default |
    |---|---|---|
    | ``n_intervals`` | ``T``: support states ``q_0 … q_T`` (the longest horizon) | 30 |
    | ``steps_per_state`` | env steps between two supports | 2 |
    | ``max_joint_speed`` | the env's limit, rad per step | 0.2 |
    | ``speed_fraction`` | the plan's hinge at this fraction of the limit (tracking headroom) | 0.9 |
    | ``safety_margin`` | obstacle hinge ``ε``: clearance the optimiser keeps | 0.3 |
    | ``goal_tolerance`` | a plan is feasible if it ends this close to the goal | 0.05 |
    | ``n_initialisations`` | initialisations tried at most | 8 |
    | ``max_iterations`` | Levenberg–Marquardt iterations per initialisation | 60 |
    | ``stop_at_first_feasible`` | early stopping: return the first feasible plan | ``True`` |
    | ``max_total_iterations`` | no new initialisation after this many iterations (deterministic budget) | 240 |
    | ``check_resolution`` | points per env step of the exact collision check | 4 |
    | ``seed`` | seed of the random IK initialisations | 0 |
    | ``adaptive_horizon`` | each initialisation over the intervals it needs (see below) | ``True`` |
    | ``min_intervals``, ``horizon_slack`` | the shortest adaptive horizon; its slack over the speed limit | 6, 3.0 |
    | ``workspace_half_width``, ``base_keepout`` | the env's bounce rules for moving obstacles | 15.0, 1.0 |

    With ``adaptive_horizon`` an initialisation spans ``horizon_slack`` times the intervals its largest joint
    motion needs at the speed limit (between ``min_intervals`` and ``n_intervals``); a plan that fails only by
    being too fast is re-optimised over the full ``n_intervals``.
    """

    n_intervals: int = 30
    steps_per_state: int = 2
    max_joint_speed: float = 0.2
    speed_fraction: float = 0.9
    safety_margin: float = 0.3
    goal_tolerance: float = 0.05
    n_initialisations: int = 8
    max_iterations: int = 60
    stop_at_first_feasible: bool = True
    check_resolution: int = 4
    seed: int = 0
    workspace_half_width: float = 15.0
    base_keepout: float = 1.0
    max_total_iterations: int = 240
    adaptive_horizon: bool = True
    min_intervals: int = 6
    horizon_slack: float = 3.0
    prior_sigma: float = 1e-4
    smooth_sigma: float = 1.0
    goal_sigma: float = 0.005
    hinge_sigma: float = 0.01

    def __post_init__(self) -> None:
        for name in ("n_intervals", "steps_per_state", "n_initialisations", "max_iterations", "check_resolution",
                     "min_intervals", "max_total_iterations"):
            validation.integer_in_range(name, getattr(self, name), 1)
        if self.min_intervals > self.n_intervals:
            raise ValueError(f"min_intervals must be <= n_intervals ({self.n_intervals}), got {self.min_intervals}")
        for name in ("max_joint_speed", "safety_margin", "goal_tolerance", "workspace_half_width", "prior_sigma",
                     "horizon_slack", "smooth_sigma", "goal_sigma", "hinge_sigma"):
            validation.number_in_range(name, getattr(self, name), 0.0)
        validation.number_in_range("speed_fraction", self.speed_fraction, 0.0, 1.0)
        validation.number_in_range("base_keepout", self.base_keepout, 0.0, low_inclusive=True)

    def with_(self, **changes: Any) -> PlannerConfig:
        return replace(self, **changes)

    @property
    def n_steps(self) -> int:
        """Env steps the plan spans."""
        return self.n_intervals * self.steps_per_state


#: The IK keeps the goal configuration clear of a moving obstacle's positions at every this many env steps.
IK_TRACK_STRIDE = 5

#: Early stopping: certify the iterate every this many Levenberg–Marquardt iterations.
EARLY_STOP_EVERY = 3

#: The feasibility oracle's generous budget: more initialisations and iterations, all of them tried.
CERTIFY_CONFIG = PlannerConfig(n_initialisations=24, max_iterations=150, stop_at_first_feasible=True,
                               n_intervals=40, max_total_iterations=1_000_000)
