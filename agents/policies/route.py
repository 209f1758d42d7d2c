"""The planner as a function of the state: route labels for distillation, and the route-following policy.

The ``planner`` policy (:mod:`agents.policies.planner`) plans once per episode and then *paces* its plan: its action
depends on where it is in time, which the observation does not carry, so a network cannot learn it from the
observation. :class:`RouteLabeler` plans **from scratch from the current state** each time it is asked (fixed
seed, no warm start, no memory), so its label is a function of the observation alone:

    Δ(s) = plan(s).steps[k] − q,      label(s) = Δ(s) / max(‖Δ(s)‖∞, max_joint_speed)

the normalized joint command towards the plan's state ``k`` env steps ahead (a *waypoint* a few steps along the
planner's route), at full speed until the waypoint is within one step (the plan itself is paced with slack for
its optimiser, which a network need not copy). Where no collision-free plan is found, the label is the
controller's own command (what the ``planner`` policy's safety layer does) and ``planned`` is false.

The executor of a route (the planner's or a network's) is the predictive shield
(:class:`agents.policies.shield.ShieldedPolicy`, ``inner_output="command"``): the waypoint command, scaled by ``gain``,
is the shield's proposal, and the shield keeps it out of the obstacles' way. :func:`route_policy` builds that
composition for any route chooser (``planner_route`` here, a network in :mod:`agents.training.route_distillation`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.policies.planner import FALLBACK_INTERVALS, _wrap
from redundant_avoid_env.observation import ObservationLayout
from redundant_avoid_env.obstacles import keepout_radii
from redundant_avoid_env.planning import PlannerConfig, plan_trajectory

__all__ = ["ROUTE_ENV_KWARGS", "RouteExecutor", "RouteLabeler", "RouteSettings", "planner_route", "route_policy"]

#: The env arguments a route policy acts under: the shield's full authority over the controller's command.
ROUTE_ENV_KWARGS = {"action_mode": "residual", "residual_scale": 2.0}


@dataclass(frozen=True)
class RouteSettings:
    """What a route label means and how it is executed.

    Attributes:
        lookahead: ``k``, env steps ahead on the plan of the waypoint (>= 1).
        gain: the executor's proposal is ``clip(gain · label, −1, 1)`` (> 0; the plan is paced with slack).
        planner_seed: seed of the planner's random initialisations (fixed: the label is a function of the state).
    """

    lookahead: int = 4
    gain: float = 1.0
    planner_seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.lookahead, bool) or not isinstance(self.lookahead, (int, np.integer)) or self.lookahead < 1:
            raise ValueError(f"lookahead must be an integer >= 1, got {self.lookahead!r}")
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise ValueError(f"gain must be a finite number > 0, got {self.gain!r}")
        object.__setattr__(self, "lookahead", int(self.lookahead))
        object.__setattr__(self, "gain", float(self.gain))
        object.__setattr__(self, "planner_seed", int(self.planner_seed))


@dataclass(frozen=True)
class RouteExecutor:
    """The ``"route"`` env wrapper's settings (:mod:`agents.policies.env_wrappers`): a network's route deployed as
    :func:`route_policy` executes it. ``config.json``: ``"env_wrapper": {"route": {"lookahead": 4, "gain": 1.0,
    "planner_seed": 0, "shield": {...}}}`` (``shield``: :class:`agents.policies.shield.ShieldConfig` settings)."""

    route: RouteSettings
    shield: Any  # ShieldConfig

    @classmethod
    def from_dict(cls, values: Any) -> RouteExecutor:
        from agents.policies.shield import ShieldConfig

        values = dict(values)
        shield = values.pop("shield", None) or {}
        known = set(RouteSettings.__dataclass_fields__)
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown route settings {unknown}; known: {sorted(known | {'shield'})}")
        return cls(RouteSettings(**values), ShieldConfig.from_dict({**dict(shield), "inner_output": "command"}))

    def to_dict(self) -> dict[str, Any]:
        return {**vars(self.route), "shield": self.shield.to_dict()}


def executed_route(env: Any, predict: Callable[[NDArray[np.float32]], NDArray[np.float32]],
                   settings: RouteExecutor) -> Any:
    """The ``"route"`` wrapper's deployed policy: ``predict`` (the network's route) executed by the shield."""
    return route_policy(env, predict, settings.route, settings.shield)


class RouteLabeler:
    """``labels(observations (N, D)) -> (commands (N, n), planned (N,))``: the planner's waypoint command of each
    row, planned from that row's state alone (see the module docstring).

    Args:
        layout: the observation layout (residual mode; extra blocks such as side features are ignored).
        settings: the lookahead and the planner's seed.
        link_lengths, max_joint_speed, workspace_half_width, base_keepout: the env's.
        retry: a failed plan is retried with the ``planner`` policy's larger budget (T = 40, 16 initialisations).
    """

    def __init__(self, layout: ObservationLayout, settings: RouteSettings | None = None,
                 link_lengths: tuple[float, ...] = (2.0,) * 6, max_joint_speed: float = 0.2,
                 workspace_half_width: float = 15.0, base_keepout: float = 1.0, retry: bool = True) -> None:
        if not layout.residual:
            raise ValueError("the route labeler reads residual-mode observations (the controller's command)")
        self.layout = layout
        self.settings = settings or RouteSettings()
        self.link_lengths = np.asarray(link_lengths, dtype=np.float64)
        self.config = PlannerConfig(seed=self.settings.planner_seed, max_joint_speed=float(max_joint_speed),
                                    workspace_half_width=float(workspace_half_width), base_keepout=float(base_keepout))
        self.retry = bool(retry)
        self.plans_made = 0
        self.planning_seconds = 0.0

    def plan_row(self, q: NDArray[np.float64], goal: NDArray[np.float64], centers: NDArray[np.float64],
                 velocities: NDArray[np.float64], radii: NDArray[np.float64]) -> Any:
        """The plan from one state (no warm start, fixed seed), retried with a larger budget if infeasible."""
        keepout = keepout_radii(centers, radii, self.config.base_keepout)
        plan = plan_trajectory(q, goal, centers, radii, velocities, config=self.config,
                               link_lengths=self.link_lengths, keepout=keepout)
        self.plans_made += 1
        self.planning_seconds += plan.solve_time
        if not plan.feasible and self.retry:
            fallback = self.config.with_(n_intervals=max(self.config.n_intervals, FALLBACK_INTERVALS),
                                         n_initialisations=max(self.config.n_initialisations, 16),
                                         max_total_iterations=max(self.config.max_total_iterations, 800))
            again = plan_trajectory(q, goal, centers, radii, velocities, config=fallback,
                                    link_lengths=self.link_lengths, keepout=keepout)
            self.plans_made += 1
            self.planning_seconds += again.solve_time
            if again.feasible or (again.collision_free and not plan.collision_free):
                plan = again
        return plan

    def __call__(self, observation: NDArray[np.floating]) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != self.layout.size or not np.all(np.isfinite(obs)):
            raise ValueError(f"observations must be a finite (N, {self.layout.size}) array, got shape {obs.shape}")
        layout = self.layout
        q_all, goal_all = layout.joint_angles(obs), layout.goal(obs)
        slots = layout.obstacles(obs)
        controller = layout.controller_command(obs)
        k, speed = self.settings.lookahead, self.config.max_joint_speed
        labels = np.array(controller, dtype=np.float64)
        planned = np.zeros(obs.shape[0], dtype=bool)
        for i in range(obs.shape[0]):
            active = slots.active[i]
            plan = self.plan_row(q_all[i], goal_all[i], slots.centers[i][active], slots.velocities[i][active],
                                 slots.radii[i][active])
            if not plan.collision_free:
                continue  # the controller's command: the planner's own safety layer
            target = plan.steps[min(k, plan.steps.shape[0] - 1)]
            delta = _wrap(target - q_all[i])
            labels[i] = delta / max(float(np.max(np.abs(delta))), speed)
            planned[i] = True
        return labels.astype(np.float32), planned


def route_policy(env: Any, chooser: Callable[[NDArray[np.float32]], NDArray[np.float32]],
                 settings: RouteSettings | None = None, shield: Any = None) -> Any:
    """``chooser`` (observations -> waypoint commands, as :class:`RouteLabeler` labels them) executed by the
    shield: the proposal is ``clip(gain · chooser(obs), −1, 1)``. ``shield``: a
    :class:`agents.policies.shield.ShieldConfig` (its ``inner_output`` is set to ``"command"``)."""
    from dataclasses import replace

    from agents.policies.shield import ShieldConfig, ShieldedPolicy

    settings = settings or RouteSettings()
    config = replace(shield or ShieldConfig(), inner_output="command")
    gain = settings.gain

    def proposal(observation: NDArray[np.float32]) -> NDArray[np.float32]:
        return np.clip(gain * np.asarray(chooser(observation), dtype=np.float64), -1.0, 1.0).astype(np.float32)

    return ShieldedPolicy(env, proposal, config)


def planner_route(env: Any, settings: RouteSettings | None = None) -> Callable[[NDArray[np.float32]],
                                                                               NDArray[np.float32]]:
    """The planner's own route choice (replanned from every state) as a chooser for :func:`route_policy`."""
    from redundant_avoid_env.config import config_of

    cfg = config_of(env)
    labeler = RouteLabeler(cfg.observation_layout, settings, tuple(cfg.link_lengths), cfg.max_joint_speed,
                           cfg.workspace_half_width, cfg.base_keepout)

    def choose(observation: NDArray[np.float32]) -> NDArray[np.float32]:
        return labeler(observation)[0]

    choose.labeler = labeler  # type: ignore[attr-defined]
    return choose
