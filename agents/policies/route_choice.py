"""A network that chooses the route, the env's controller that drives it: the ``"route_choice"`` composition.

The route is a discrete choice among :class:`ViaPoints`' options, each a function of the observation alone:

* option 0: the goal itself (the controller's own, local route);
* options ``1..AM``: pass the *blocking* obstacle (the active one nearest the end-effector–goal segment, net of
  its radius) on its left, through a via-point at angle ``angles[a]`` from the obstacle→goal direction and
  clearance ``margins[j]`` from its rim (option ``1 + a M + j``), then go to the goal;
* options ``AM+1..2AM``: the same on its right.

The via-point of a side option is ``c + (r + m) (cos θ û + s sin θ p̂)`` (``c``, ``r`` the blocking obstacle's
centre and radius, ``û`` the unit obstacle→goal direction and ``p̂`` its left normal, ``s = ±1``). The default
``angles = (90,)`` puts it straight beside the obstacle (``c + s (r + m) p̂``); 30° passes the obstacle's
goal-side flank. It stays put while the arm moves past a static obstacle, so the choice is stable along a route.
The executor is the analytic null-space controller (:class:`~redundant_avoid_env.controller.NullSpaceController`,
the env's own settings) aimed at the chosen via-point instead of the goal, until the end-effector is within
``switch_radius`` of it or nearer the goal than it (:func:`passed`); it keeps the links off the obstacles as it does
for the goal. No planner and no shield run at deployment.

A route chooser scores the options, ``(N, F) inputs -> (N, K) scores`` (the inputs: :attr:`ViaPoints.inputs`); the
highest score wins (ties: the lowest option, so the goal itself first). The distilled network
(:mod:`agents.training.route_choice`) regresses each option's *value*: ``1 − T/T_max`` if the controller, committed
to that option from this state, reaches the goal in ``T`` steps without a collision, else ``−1``; its argmax is the
fastest route that works.

The policy's decision path is compiled (:mod:`redundant_avoid_env.route_geometry`: the goal-frame inputs in
one pass, the chosen via-point, target and controller command in another), bit for bit the numpy path it replaced
(``tests/oracle/route_choice.py``); :meth:`ViaPoints.vias`, :func:`route_targets` and :func:`passed` stay in numpy
for the training's expert, which needs every option's via-point.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from redundant_avoid_env import route_geometry
from redundant_avoid_env.arm import link_angles_batch
from redundant_avoid_env.config import config_of
from redundant_avoid_env.controller import NullSpaceController
from redundant_avoid_env.validation import dataclass_from_dict, integer_in_range

__all__ = ["FILTER_FALLBACKS", "INPUTS", "ROUTE_CHOICE_ENV_KWARGS", "RouteChoicePolicy", "ViaPoints",
           "blocking_obstacle", "chooser_input_size", "goal_frame_features", "goal_frame_inputs", "passed",
           "route_targets"]

#: The env arguments the composition acts under: the controller's command is the action (joint velocity mode),
#: and the observation carries which way round each obstacle lies (pure geometry, no controller output).
ROUTE_CHOICE_ENV_KWARGS: dict[str, Any] = {"action_mode": "joint_velocity", "obstacle_side_features": True}
#: What a route chooser may read (:attr:`ViaPoints.inputs`).
INPUTS = ("goal_frame", "observation")
#: What acts when test-time filtering finds no working option (:attr:`ViaPoints.filter_fallback`).
FILTER_FALLBACKS = ("network", "stop")


@dataclass(frozen=True)
class ViaPoints:
    """The route options (the ``"route_choice"`` env wrapper's settings, ``config.json``:
    ``"env_wrapper": {"route_choice": {"margins": [...], "switch_radius": 0.6}}``).

    Attributes:
        margins: clearances from the blocking obstacle's rim of the side via-points (world units, each > 0).
        switch_radius: within this distance of its via-point the end-effector heads for the goal (> 0).
        inputs: what the network reads: ``"goal_frame"`` (:func:`goal_frame_features`: the arm, the goal and the
            obstacles rotated so that the goal lies on +x) or ``"observation"`` (the env's observation as is).
        angles: the side via-points' angles from the obstacle→goal direction, in degrees (each in (0, 180)).
        filter_top_k: test-time filtering (:mod:`agents.policies.route_filter`): at an episode's start, check up to
            this many of the network's best options by one committed rollout each and hold the first that works
            (``0``: no filtering, the memoryless composition; at most :attr:`n_options`).
        filter_fallback: with filtering, what acts when none of the checked options works: ``"network"`` (the
            memoryless composition) or ``"stop"`` (a zero command: the arm holds still).
    """

    margins: tuple[float, ...] = (0.5, 1.0, 2.0, 3.5, 5.0)
    switch_radius: float = 0.6
    inputs: str = "goal_frame"
    angles: tuple[float, ...] = (90.0,)
    filter_top_k: int = 0
    filter_fallback: str = "network"

    def __post_init__(self) -> None:
        margins = tuple(float(m) for m in self.margins)
        if not margins or not all(np.isfinite(m) and m > 0 for m in margins):
            raise ValueError(f"margins must be a non-empty list of finite numbers > 0, got {self.margins!r}")
        radius = float(self.switch_radius)
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"switch_radius must be a finite number > 0, got {self.switch_radius!r}")
        if self.inputs not in INPUTS:
            raise ValueError(f"inputs must be one of {INPUTS}, got {self.inputs!r}")
        try:
            angles = tuple(float(a) for a in self.angles)
        except (TypeError, ValueError):
            angles = ()
        if not angles or not all(np.isfinite(a) and 0.0 < a < 180.0 for a in angles):
            raise ValueError(f"angles must be a non-empty list of degrees in (0, 180), got {self.angles!r}")
        object.__setattr__(self, "angles", angles)
        object.__setattr__(self, "margins", margins)
        object.__setattr__(self, "switch_radius", radius)
        object.__setattr__(self, "filter_top_k", integer_in_range("filter_top_k", self.filter_top_k, 0,
                                                                  self.n_options))
        if self.filter_fallback not in FILTER_FALLBACKS:
            raise ValueError(f"filter_fallback must be one of {FILTER_FALLBACKS}, got {self.filter_fallback!r}")

    @property
    def n_options(self) -> int:
        """``K = 1 + 2 A M``."""
        return 1 + 2 * len(self.angles) * len(self.margins)

    @property
    def directions(self) -> NDArray[np.float64]:
        """``(A, 2)``: each angle's ``(cos θ, sin θ)``, exactly ``(0, 1)`` at 90° (so that the default options'
        via-points are ``c + s (r + m) p̂`` to the bit)."""
        return np.array([(0.0, 1.0) if a == 90.0 else (np.cos(np.deg2rad(a)), np.sin(np.deg2rad(a)))
                         for a in self.angles], dtype=np.float64)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ViaPoints:
        return dataclass_from_dict(cls, values, "route_choice settings")

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"margins": list(self.margins), "switch_radius": self.switch_radius,
                               "inputs": self.inputs}
        if self.angles != (90.0,):  # the default is left out: the files written before angles existed stay equal
            out["angles"] = list(self.angles)
        if self.filter_top_k:  # likewise for filtering
            out["filter_top_k"] = self.filter_top_k
            out["filter_fallback"] = self.filter_fallback
        return out

    def mirror_values(self, values: NDArray[np.floating]) -> NDArray[np.floating]:
        """Option values ``(N, K)`` of the mirrored states (left and right swap; :func:`goal_frame_features`)."""
        m = len(self.angles) * len(self.margins)
        return np.concatenate([values[:, :1], values[:, 1 + m:], values[:, 1:1 + m]], axis=1)

    def vias(self, end_effector: NDArray[np.float64], goal: NDArray[np.float64], centers: NDArray[np.float64],
             radii: NDArray[np.float64], active: NDArray[np.bool_]) -> NDArray[np.float64]:
        """``(N, K, 2)`` via-points of every option (option 0, and every option where no obstacle is active: the
        goal)."""
        out = np.repeat(goal[:, None, :], self.n_options, axis=1)
        k, present = blocking_obstacle(end_effector, goal, centers, radii, active)
        rows = np.flatnonzero(present)
        if rows.size == 0:
            return out
        c = centers[rows, k[rows]]
        r = radii[rows, k[rows]]
        u = goal[rows] - c
        u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-9)
        normal = np.stack([-u[:, 1], u[:, 0]], axis=1)
        reach = r[:, None] + np.asarray(self.margins)[None, :]  # (R, M)
        option = 1
        for side in (1.0, -1.0):  # left (+) then right (-)
            for cos_a, sin_a in self.directions:
                direction = cos_a * u + (side * sin_a) * normal  # (R, 2); 90°: exactly side * normal
                out[rows, option:option + reach.shape[1]] = c[:, None, :] + reach[:, :, None] * direction[:, None, :]
                option += reach.shape[1]
        return out


def blocking_obstacle(end_effector: NDArray[np.float64], goal: NDArray[np.float64], centers: NDArray[np.float64],
                      radii: NDArray[np.float64], active: NDArray[np.bool_]) -> tuple[NDArray[np.int64],
                                                                                       NDArray[np.bool_]]:
    """Per row, the active obstacle nearest the end-effector–goal segment net of its radius, and whether any is
    active: ``(index (N,), present (N,))``."""
    seg = goal - end_effector
    length_sq = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-12)
    t = np.clip(np.einsum("ikj,ij->ik", centers - end_effector[:, None, :], seg) / length_sq[:, None], 0.0, 1.0)
    nearest = end_effector[:, None, :] + t[:, :, None] * seg[:, None, :]
    gap = np.linalg.norm(nearest - centers, axis=2) - radii
    gap = np.where(active, gap, np.inf)
    return np.argmin(gap, axis=1), np.any(active, axis=1)


def goal_frame_features(layout: Any, link_lengths: NDArray[np.float64],
                        observation: NDArray[np.floating]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The state in the goal's frame (base at the origin, the goal on +x), and the sign per feature that mirrors
    it across the base–goal line: ``(features (N, F), mirror (F,))``.

    The route choice is a geometric decision that does not change when the whole scene turns about the base, so the
    chooser reads it in the frame where the goal lies on +x: the goal's distance, the joints' positions and the
    links' directions, each obstacle's centre, velocity, radius and presence, and each link's clearance (lengths
    in units of the reach). Mirroring across the base–goal line negates the ``y`` entries and swaps the left and
    right options (:meth:`ViaPoints.mirror_values`), which doubles the labelled states for free. One compiled pass
    (:func:`~redundant_avoid_env.route_geometry.route_inputs_batch`), the one the policy acts with.
    """
    features = goal_frame_inputs(layout, link_lengths, np.asarray(observation, dtype=np.float64))[0]
    xy = np.array([1.0, -1.0])
    n, k = int(layout.n_joints), int(layout.n_obstacles)
    mirror = np.concatenate([[1.0], np.tile(xy, 2 * n), np.tile(np.concatenate([xy, xy, [1.0, 1.0]]), k),
                             np.ones(n)])
    return features, mirror.astype(np.float32)


def goal_frame_inputs(layout: Any, link_lengths: NDArray[np.float64], obs: NDArray[np.float64]) -> tuple[Any, ...]:
    """:func:`~redundant_avoid_env.route_geometry.route_inputs_batch` of observations ``obs (N, D)`` (float64):
    ``(features, positions, goal, end-effector, centers, velocities, radii, active)``. The angles' ``arctan2`` /
    ``cos`` / ``sin`` are numpy's (numba's differ in the last bit on some CPUs), the rest is compiled."""
    obs = np.ascontiguousarray(obs, dtype=np.float64)
    if obs.ndim != 2 or obs.shape[1] != layout.size:
        raise ValueError(f"observations must be an (N, {layout.size}) array, got shape {obs.shape}")
    slices = layout.slices
    angles = link_angles_batch(np.arctan2(obs[:, slices["sin_q"]], obs[:, slices["cos_q"]]))
    goal = obs[:, slices["goal"]] * float(layout.reach)
    bearing = np.arctan2(goal[:, 1], goal[:, 0])
    index = np.array([*(slices[name].start for name in ("end_effector", "goal", "obstacles", "link_clearance")),
                      int(layout.n_obstacles)], dtype=np.int64)
    return route_geometry.route_inputs_batch(obs, np.cos(angles), np.sin(angles), np.cos(bearing), np.sin(bearing),
                                             index, float(layout.reach),
                                             np.ascontiguousarray(link_lengths, dtype=np.float64))


def chooser_input_size(settings: ViaPoints, config: Any) -> int:
    """How many numbers the chooser reads in an env of ``config`` (:attr:`ViaPoints.inputs`)."""
    layout = config.observation_layout
    if settings.inputs == "observation":
        return int(layout.size)
    n, k = int(config.arm.n_joints), int(config.n_obstacles)
    return 1 + 4 * n + 6 * k + n  # goal distance, joint points and link directions, obstacle slots, clearances


def route_targets(vias: NDArray[np.float64], choice: NDArray[np.int64], end_effector: NDArray[np.float64],
                  goal: NDArray[np.float64], switch_radius: float) -> NDArray[np.float64]:
    """``(N, 2)``: the chosen option's via-point, or the goal once the via-point no longer helps (:func:`passed`)."""
    target = vias[np.arange(vias.shape[0]), choice]
    return np.where(passed(target, end_effector, goal, switch_radius)[:, None], goal, target)


def passed(via: NDArray[np.float64], end_effector: NDArray[np.float64], goal: NDArray[np.float64],
           switch_radius: float) -> NDArray[np.bool_]:
    """``(N,)``: the end-effector is within ``switch_radius`` of its via-point, or already nearer the goal than
    the via-point is. The second rule keeps a route memoryless and monotone: once past the obstacle's flank, the
    way on is the goal, so a chooser that keeps naming the option cannot pull the arm back to it."""
    near = np.linalg.norm(end_effector - via, axis=1) < switch_radius
    return near | (np.linalg.norm(end_effector - goal, axis=1) <= np.linalg.norm(via - goal, axis=1))


class RouteChoicePolicy:
    """``scores`` (observations ``(N, D)`` -> ``(N, K)``) choosing the route, the env's controller executing it.

    Args:
        env: the env (or its config) it acts in: ``joint_velocity`` mode, the observation it reads (``residual``
            mode as the shield's inner policy: the shield then executes the controller's command to the option).
        scores: the route chooser (the distilled network's :meth:`~agents.policies.model_files.MlpPolicy.__call__`).
        settings: the options (:class:`ViaPoints`).

    Attributes:
        margins, directions: the options' clearances ``(M,)`` and ``(cos θ, sin θ)`` per angle ``(A, 2)``, as the
            compiled route kernels read them (:mod:`redundant_avoid_env.route_geometry`).
        last_choice: the options chosen at the last call.
    """

    def __init__(self, env: Any, scores: Callable[[NDArray[np.float32]], NDArray[np.float32]],
                 settings: ViaPoints | None = None) -> None:
        config = config_of(env)
        self.settings = settings or ViaPoints()
        # Its output is always a normalized joint command. In residual mode it is the shield's inner policy
        # (env_wrapper {"route_choice": ..., "shield": {"inner_output": "command"}}, checked by
        # check_env_wrapper), which reads the same fields from the residual observation's own layout.
        if config.action_mode not in ("joint_velocity", "residual"):
            raise ValueError(f"the route_choice composition acts in action_mode 'joint_velocity' (or 'residual' "
                             f"under the shield), got {config.action_mode!r}")
        if config.action_mode == "residual" and self.settings.inputs != "goal_frame":
            raise ValueError("the route_choice composition under the shield reads goal_frame inputs (the raw "
                             "observation of residual mode is another vector)")
        self.scores = scores
        self.layout = config.observation_layout
        self.controller = NullSpaceController(config.arm, config.controller_config)
        self.max_joint_speed = float(config.max_joint_speed)
        self.link_lengths = np.asarray(config.link_lengths, dtype=np.float64)
        self.margins = np.asarray(self.settings.margins, dtype=np.float64)
        self.directions = np.ascontiguousarray(self.settings.directions)
        self.last_choice: NDArray[np.int64] = np.zeros(0, dtype=np.int64)

    def choose(self, observation: NDArray[np.float32]) -> NDArray[np.int64]:
        """The chosen option per row (``argmax`` of the scores; ties: the lowest option)."""
        return self._choose(observation, self.geometry(observation)[0])

    def inputs(self, observation: NDArray[np.floating]) -> NDArray[np.float32]:
        """What the chooser reads (:attr:`ViaPoints.inputs`)."""
        if self.settings.inputs == "observation":
            return np.asarray(observation, dtype=np.float32)
        return self.geometry(observation)[0]

    def command(self, observation: NDArray[np.floating], choice: NDArray[np.int64]) -> NDArray[np.float32]:
        """The controller's normalized command ``(N, n)`` towards each row's option ``choice``."""
        return self._command(self.geometry(observation), choice)

    def batch(self, observation: NDArray[np.floating]) -> tuple[NDArray[np.float32], bool]:
        """``(observations (N, D) float32, whether one observation was given)``; ``ValueError`` unless finite and
        of the layout's width."""
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if batch.ndim != 2 or batch.shape[1] != self.layout.size or not np.isfinite(batch).all():
            raise ValueError(f"observations must be a finite (N, {self.layout.size}) array, got shape {obs.shape}")
        return batch, single

    def __call__(self, observation: NDArray[np.floating]) -> NDArray[np.float32]:
        batch, single = self.batch(observation)
        geometry = self.geometry(batch)  # one compiled pass serves the chooser's inputs and the command
        self.last_choice = self._choose(batch, geometry[0])
        action = self._command(geometry, self.last_choice)
        return action[0] if single else action

    def geometry(self, observation: NDArray[np.floating]) -> tuple[Any, ...]:
        """:func:`goal_frame_inputs` of the observations (as float64, the numpy path's precision)."""
        return goal_frame_inputs(self.layout, self.link_lengths, np.asarray(observation, dtype=np.float64))

    def option_scores(self, observation: NDArray[np.floating], features: NDArray[np.float32]) -> NDArray[np.float64]:
        """The chooser's ``(N, K)`` scores of the observations (``features``: their goal-frame inputs, the first of
        :meth:`geometry`'s arrays); ``ValueError`` unless it gives one row of ``K`` per observation."""
        inputs = np.asarray(observation, dtype=np.float32) if self.settings.inputs == "observation" else features
        scores = np.asarray(self.scores(inputs), dtype=np.float64)
        if scores.shape != (inputs.shape[0], self.settings.n_options):
            raise ValueError(f"the route chooser must give ({inputs.shape[0]}, {self.settings.n_options}) scores, "
                             f"got {scores.shape}")
        return scores

    def _choose(self, observation: NDArray[np.floating], features: NDArray[np.float32]) -> NDArray[np.int64]:
        return np.argmax(self.option_scores(observation, features), axis=1)

    def _command(self, geometry: tuple[Any, ...], choice: NDArray[np.int64]) -> NDArray[np.float32]:
        _, positions, goal, ee, centers, velocities, radii, active = geometry
        choice = np.ascontiguousarray(choice, dtype=np.int64)
        if (choice.shape != (positions.shape[0],) or (choice < 0).any()
                or (choice >= self.settings.n_options).any()):
            raise ValueError(f"choice must be {positions.shape[0]} options in 0..{self.settings.n_options - 1}, "
                             f"got {choice!r}")
        return route_geometry.route_command_batch(positions, goal, ee, centers, velocities, radii, active, choice,
                                                  self.margins, self.directions, self.settings.switch_radius,
                                                  self.controller.params,
                                                  self.max_joint_speed)[0]
