"""The factor-graph planner (:mod:`redundant_avoid_env.planning`) as a batched policy.

Every sub-env row keeps its own plan. The policy reads everything from the observation (joint angles from
``atan2(sin, cos)``, goal and obstacles from their reach-scaled positions, the controller's command from the last
``n`` entries) and

* **plans** at the start of each episode (detected as a jump of the joints or the goal away from what the last
  action must have produced) from the observed start, goal and obstacles;
* **tracks** the plan: the command is the joint-space step to the plan's next env-step state, divided by
  ``max_joint_speed`` and clipped to ``[-1, 1]`` (so the env's joint-speed limit always holds). It runs in
  ``residual`` mode with ``residual_scale = 2``, where the action ``(d − c) / 2`` turns the controller's command
  ``c`` into exactly ``d``;
* keeps the **null-space controller as the local safety layer**: when the plan is not collision-free, has run out
  short of the goal, or its next state would come within ``safety_clearance`` of an obstacle predicted one step
  ahead, the action is zero (the controller's own command) and a replan follows;
* **replans** when an obstacle deviates from its prediction by more than ``deviation_tolerance`` (a bounce the
  prediction missed, an obstacle appearing), every ``replan_every`` steps if set, and when the plan runs out;
  warm-started from the previous plan shifted to the current step (a replan keeps the previous arrival time);
  a plan that is not feasible is retried at once with a larger budget (T = 40, 16 initialisations).

``make_planner_policy(seed=0, **options) -> (predict, env_kwargs)`` builds it for the evaluation harness.

The feasibility oracle (:func:`certify_episodes`) certifies an episode solvable by either of two certificates,
each a trajectory verified by the same exact check (sound: a certified instance is solvable; not complete):

* **offline**: a plan of :func:`redundant_avoid_env.planning.certify` (generous budget, no replanning) passes it;
* **closed loop** (:func:`closed_loop_certificate`): the joint trajectory the env executed under this policy
  (it replans) passes :func:`redundant_avoid_env.planning.check_trajectory` — 4 points per env step, obstacles
  moved by the env's own rule, speed limit, and the end within the env's ``goal_tolerance`` of the goal; tried
  with the planner variants :data:`CLOSED_LOOP_VARIANTS` in turn until one passes.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.policies.baseline import FULL_AUTHORITY_ENV_KWARGS as ENV_KWARGS
from redundant_avoid_env.evaluation import episode_quota
from redundant_avoid_env.observation import ObservationLayout
from redundant_avoid_env.obstacles import advance_obstacles, keepout_radii
from redundant_avoid_env.planning import (
    CERTIFY_CONFIG,
    Plan,
    PlannerConfig,
    TrajectoryCheck,
    certify,
    check_trajectory,
    plan_trajectory,
    predict_centers,
    trajectory_clearance,
)
from redundant_avoid_env.scenarios import Instance

__all__ = ["ENV_KWARGS", "PlannerPolicy", "make_planner_policy", "episode_instances", "certify_episodes",
           "success_over_certified", "Certification", "closed_loop_certificate", "run_planner_on_instance",
           "CLOSED_LOOP_VARIANTS"]

#: The env arguments the policy acts under: the residual's full authority over the controller.


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.mod(angle + np.pi, 2 * np.pi) - np.pi


@dataclass
class _Row:
    """What the policy remembers of one sub-env's episode."""

    goal: NDArray[np.float64]
    keepout: NDArray[np.float64]
    active: NDArray[np.bool_]
    plan: Plan | None = None
    track: NDArray[np.float64] | None = None  # predicted centres over the plan, (steps + 1, K, 2)
    step: int = 0  # env steps since the plan started
    expected_q: NDArray[np.float64] | None = None
    steps_since_plan: int = 0
    force_replan: bool = False


class PlannerPolicy:
    """The planner as ``predict(observations (N, obs_dim)) -> actions (N, n)`` on an env made with
    :data:`ENV_KWARGS` (any ``n_obstacles``; the slots are read from the observation's size).

    Args:
        config: planner settings; its ``max_joint_speed``, ``workspace_half_width`` and ``base_keepout`` must be
            the env's (defaults match the env's defaults).
        link_lengths: the arm's links.
        replan_every: replan after this many steps of one plan (0: only on deviations and when the plan ends).
        deviation_tolerance: replan when an obstacle is this far from its predicted position.
        safety_clearance: hand over to the controller for a step when the plan's next state would come this close.
        residual_scale: the env's ``residual_scale`` (2.0 gives the plan full authority).
    """

    def __init__(self, config: PlannerConfig | None = None, link_lengths: tuple[float, ...] = (2.0,) * 6,
                 replan_every: int = 0, deviation_tolerance: float = 0.05, safety_clearance: float = 0.05,
                 residual_scale: float = 2.0) -> None:
        if isinstance(replan_every, bool) or not isinstance(replan_every, (int, np.integer)) or replan_every < 0:
            raise ValueError(f"replan_every must be an integer >= 0, got {replan_every!r}")
        for name, value in (("deviation_tolerance", deviation_tolerance), ("safety_clearance", safety_clearance),
                            ("residual_scale", residual_scale)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        self.config = config or PlannerConfig()
        self.link_lengths = np.asarray(link_lengths, dtype=np.float64)
        self.n_joints = int(self.link_lengths.size)
        self.reach = float(self.link_lengths.sum())
        self.replan_every = int(replan_every)
        self.deviation_tolerance = float(deviation_tolerance)
        self.safety_clearance = float(safety_clearance)
        self.residual_scale = float(residual_scale)
        self.rows: list[_Row | None] = []
        self.plans_made = 0
        self.planning_seconds = 0.0
        self.history: list[list[Plan]] = []  # plans of each row's current episode (for figures)
        self._layouts: dict[int, ObservationLayout] = {}

    # ------------------------------------------------------------------------------------------------------
    def decode(self, obs: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """Joint angles, goal, obstacles and controller command of a batch of residual-mode observations."""
        n = self.n_joints
        extra = obs.shape[1] - (4 * n + 6)
        if obs.ndim != 2 or extra < 0 or extra % 6:
            raise ValueError(f"observations must have shape (N, {4 * n + 6} + 6 K) (residual mode, no link "
                             f"features: an env made with {ENV_KWARGS}), got {obs.shape}")
        layout = self._layout(extra // 6)
        obstacles = layout.obstacles(obs)
        return {"q": layout.joint_angles(obs), "goal": layout.goal(obs), "centers": obstacles.centers,
                "velocities": obstacles.velocities, "radii": obstacles.radii, "active": obstacles.active,
                "command": layout.controller_command(obs)}

    def _layout(self, n_obstacles: int) -> ObservationLayout:
        """The env's observation layout for ``n_obstacles`` slots (residual mode, no link features)."""
        layout = self._layouts.get(n_obstacles)
        if layout is None:
            layout = self._layouts[n_obstacles] = ObservationLayout(self.n_joints, n_obstacles, residual=True,
                                                                    reach=self.reach)
        return layout

    def __call__(self, observation: NDArray[np.floating]) -> NDArray[np.float32]:
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim != 2 or not np.all(np.isfinite(obs)):
            raise ValueError(f"observations must be a finite (N, obs_dim) array, got shape {obs.shape}")
        data = self.decode(obs)
        n_rows = obs.shape[0]
        if len(self.rows) != n_rows:
            self.rows = [None] * n_rows
            self.history = [[] for _ in range(n_rows)]
        actions = np.zeros((n_rows, self.n_joints), dtype=np.float32)
        for i in range(n_rows):
            actions[i] = self._act(i, {key: value[i] for key, value in data.items()})
        return actions

    def reset(self) -> None:
        """Forget every row's plan (the next call plans afresh)."""
        self.rows = []
        self.history = []

    # ------------------------------------------------------------------------------------------------------
    def _act(self, i: int, d: dict[str, NDArray[np.float64]]) -> NDArray[np.float32]:
        q, goal, active = d["q"], d["goal"], d["active"]
        row = self.rows[i]
        new_episode = (row is None or np.max(np.abs(goal - row.goal)) > 1e-4 or row.expected_q is None
                       or np.max(np.abs(_wrap(q - row.expected_q))) > 1e-3 or np.any(active != row.active))
        if new_episode:
            centers, radii = d["centers"][active], d["radii"][active]
            row = _Row(goal=goal.copy(), keepout=keepout_radii(centers, radii, self.config.base_keepout),
                       active=active.copy())
            self.rows[i] = row
            self.history[i] = []
            self._plan(i, row, d, warm=False)
        else:
            row.step += 1
            row.steps_since_plan += 1
            if self._needs_replan(row, d):
                self._plan(i, row, d, warm=True)
        command = self._track(row, d)
        if command is None:  # the safety layer: the controller's own command this step
            action = np.zeros(self.n_joints)
        else:
            action = np.clip((command - d["command"]) / self.residual_scale, -1.0, 1.0)
        action32 = action.astype(np.float32)
        applied = np.clip(d["command"] + self.residual_scale * action32.astype(np.float64), -1.0, 1.0)
        row.expected_q = _wrap(q + self.config.max_joint_speed * applied)
        return action32

    def _needs_replan(self, row: _Row, d: dict[str, NDArray[np.float64]]) -> bool:
        if row.force_replan or row.plan is None:
            return True
        if self.replan_every and row.steps_since_plan >= self.replan_every:
            return True
        if row.track is not None and row.track.shape[1]:
            predicted = row.track[min(row.step, row.track.shape[0] - 1)]
            if np.max(np.abs(predicted - d["centers"][row.active])) > self.deviation_tolerance:
                return True
        return row.step >= row.plan.steps.shape[0] - 1 and not row.plan.goal_reached

    def _plan(self, i: int, row: _Row, d: dict[str, NDArray[np.float64]], warm: bool) -> None:
        active = row.active
        centers, velocities, radii = d["centers"][active], d["velocities"][active], d["radii"][active]
        config = self.config
        warm_start = None
        if warm and row.plan is not None:
            # Keep the previous arrival time (a replan every k steps must not push the goal back each time),
            # warm-started from the previous plan resampled at the new supports and re-anchored at the joints.
            remaining = row.plan.steps.shape[0] - 1 - row.step
            n_intervals = int(np.clip(np.ceil(remaining / config.steps_per_state), MIN_REPLAN_INTERVALS,
                                      config.n_intervals))
            config = config.with_(n_intervals=n_intervals, min_intervals=min(n_intervals, config.min_intervals))
            index = np.minimum(row.step + np.arange(n_intervals + 1) * config.steps_per_state,
                               row.plan.steps.shape[0] - 1)
            warm_start = row.plan.steps[index]
            warm_start = warm_start - (warm_start[0] - d["q"])
        plan = plan_trajectory(d["q"], d["goal"], centers, radii, velocities, config=config,
                               link_lengths=self.link_lengths, keepout=row.keepout, warm_start=warm_start)
        self.planning_seconds += plan.solve_time
        if not plan.feasible:  # a larger budget: the full (or a longer) horizon, more initialisations
            fallback = self.config.with_(n_intervals=max(self.config.n_intervals, FALLBACK_INTERVALS),
                                         n_initialisations=max(self.config.n_initialisations, 16),
                                         max_total_iterations=max(self.config.max_total_iterations, 800))
            retry = plan_trajectory(d["q"], d["goal"], centers, radii, velocities, config=fallback,
                                    link_lengths=self.link_lengths, keepout=row.keepout)
            self.planning_seconds += retry.solve_time
            if retry.feasible or (retry.collision_free and not plan.collision_free):
                plan = retry
        self.plans_made += 1
        self.history[i].append(plan)
        if row.plan is None or plan.collision_free or not row.plan.collision_free:
            row.plan = plan
        row.track = predict_centers(centers, velocities, radii, plan.steps.shape[0] - 1,
                                    self.config.workspace_half_width, row.keepout)
        row.step = 0
        row.steps_since_plan = 0
        row.force_replan = False

    def _track(self, row: _Row, d: dict[str, NDArray[np.float64]]) -> NDArray[np.float64] | None:
        """The normalized command towards the plan's next state, or ``None`` to hand over to the controller."""
        plan = row.plan
        if plan is None or not plan.collision_free:
            row.force_replan = True
            return None
        last = plan.steps.shape[0] - 1
        if row.step >= last and not plan.goal_reached:
            row.force_replan = True
            return None
        target = plan.steps[min(row.step + 1, last)]
        command = np.clip(_wrap(target - d["q"]) / self.config.max_joint_speed, -1.0, 1.0)
        active = row.active
        if np.any(active):
            centers, velocities, radii = d["centers"][active], d["velocities"][active], d["radii"][active]
            ahead, _ = advance_obstacles(centers[None], velocities[None], radii[None],
                                         self.config.workspace_half_width, row.keepout[None])
            q_next = d["q"] + self.config.max_joint_speed * command
            clearance = trajectory_clearance(q_next[None], self.link_lengths, ahead, radii)[0]
            if clearance < self.safety_clearance:
                row.force_replan = True
                return None
        return command


#: Horizon (intervals) of the second attempt when a plan fails.
FALLBACK_INTERVALS = 40

#: A replan keeps the previous arrival time but spans at least this many intervals.
MIN_REPLAN_INTERVALS = 5

_POLICY_OPTIONS = ("replan_every", "deviation_tolerance", "safety_clearance", "link_lengths")


def make_planner_policy(seed: int = 0, **options: Any) -> tuple[PlannerPolicy, dict[str, Any]]:
    """The ``planner`` policy and the env keyword arguments it needs (:data:`ENV_KWARGS`).

    ``options``: any :class:`~redundant_avoid_env.planning.PlannerConfig` field (e.g. ``n_intervals``,
    ``n_initialisations``, ``max_joint_speed``) and the :class:`PlannerPolicy` arguments ``replan_every``,
    ``deviation_tolerance``, ``safety_clearance``, ``link_lengths``. ``seed`` seeds the planner's random
    initialisations (the same seed gives the same plans).
    """
    config_names = {f.name for f in fields(PlannerConfig)}
    unknown = set(options) - config_names - set(_POLICY_OPTIONS)
    if unknown:
        raise ValueError(f"unknown planner options {sorted(unknown)}; allowed: PlannerConfig fields "
                         f"{sorted(config_names)} and {_POLICY_OPTIONS}")
    config = PlannerConfig(seed=int(seed), **{k: v for k, v in options.items() if k in config_names})
    policy_kwargs = {k: v for k, v in options.items() if k in _POLICY_OPTIONS}
    env_kwargs = dict(ENV_KWARGS)
    if config.max_joint_speed != PlannerConfig().max_joint_speed:
        env_kwargs["max_joint_speed"] = config.max_joint_speed
    if "link_lengths" in policy_kwargs:
        env_kwargs["link_lengths"] = tuple(policy_kwargs["link_lengths"])
    return PlannerPolicy(config, **policy_kwargs), env_kwargs


# ----------------------------------------------------------------------------------------------------------
# The feasibility oracle on the evaluation harness's episodes
# ----------------------------------------------------------------------------------------------------------


def episode_instances(n_episodes: int, seed: int, env_kwargs: dict[str, Any] | None = None, n_envs: int = 64
                      ) -> list[Instance]:
    """The instances :func:`agents.evaluation.harness.run_episodes` runs for the same arguments, in its result order
    (sub-env ``i`` seeded ``seed + i``, its episodes drawn in turn from its own generator)."""
    from gymnasium.utils import seeding

    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    n_envs = int(min(n_envs, n_episodes))
    venv = RedundantAvoidVectorEnv(num_envs=1, **(env_kwargs or {}))
    settings = venv.settings
    venv.close()
    instances = []
    for i, quota in enumerate(episode_quota(n_episodes, n_envs)):
        generator = seeding.np_random(int(seed + i))[0]
        instances.extend(settings.draw_instance(generator, None)[0] for _ in range(int(quota)))
    return instances


@dataclass(frozen=True)
class Certification:
    """The oracle's verdict on one episode: the offline plan and (optionally) the closed-loop check.

    ``feasible`` (certified solvable) holds if either certificate holds; each is a trajectory that passed the
    exact check, so the verdict is sound."""

    plan: Plan | None
    closed_loop: TrajectoryCheck | None = None

    @property
    def offline_feasible(self) -> bool:
        return bool(self.plan is not None and self.plan.feasible)

    @property
    def closed_loop_feasible(self) -> bool:
        return bool(self.closed_loop is not None and self.closed_loop.feasible)

    @property
    def feasible(self) -> bool:
        return self.offline_feasible or self.closed_loop_feasible


#: Env arguments that fix an episode's dynamics (passed on to the closed-loop env; policy arguments are the
#: planner's own :data:`ENV_KWARGS`).
_DYNAMICS_KEYS = ("scenario", "n_obstacles", "obstacle_speed_range", "base_keepout", "workspace_half_width",
                  "max_joint_speed", "link_lengths", "goal_tolerance", "obstacle_radius")


def run_planner_on_instance(instance: Instance, env_kwargs: dict[str, Any] | None = None, max_steps: int = 200,
                            seed: int = 0, **options: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """Run the planner policy on one instance in the env (``env_kwargs``' dynamics, the instance pinned by
    reset options) and record what the env executed: joint angles ``(S + 1, n)`` at env steps, obstacle centres
    ``(S + 1, K, 2)`` and the env's ``is_success``. Stops at termination or after ``max_steps``."""
    import gymnasium as gym

    import redundant_avoid_env  # noqa: F401  (registers the env)
    from redundant_avoid_env.config import config_of

    kwargs = {k: v for k, v in (env_kwargs or {}).items() if k in _DYNAMICS_KEYS}
    env = gym.make("RedundantAvoid-v0", max_episode_steps=max_steps, **{**kwargs, **ENV_KWARGS})
    config = config_of(env.unwrapped)
    # The planner predicts the obstacles by the env's own rules (as the registered ``planner`` policy does).
    env_options = {"link_lengths": tuple(config.link_lengths), "max_joint_speed": config.max_joint_speed,
                   "workspace_half_width": config.workspace_half_width, "base_keepout": config.base_keepout}
    policy, _ = make_planner_policy(seed=seed, **{**env_options, **options})
    scenario = kwargs.get("scenario", "random")
    obs, _ = env.reset(seed=0, options={"scenario": scenario, "q0": instance.q0, "goal": instance.goal,
                                        "centers": instance.centers, "velocities": instance.velocities,
                                        "radii": instance.radii})
    task = env.unwrapped.task
    k = instance.n_obstacles
    joints, centers = [task.q[0].copy()], [task.centers[0, :k].copy()]
    success = False
    try:
        for _ in range(max_steps):
            obs, _, terminated, truncated, info = env.step(policy(obs[None])[0])
            joints.append(task.q[0].copy())
            centers.append(task.centers[0, :k].copy())
            if terminated or truncated:
                success = bool(info["is_success"])
                break
    finally:
        env.close()
    return np.array(joints), np.array(centers), success


#: Planner variants the closed-loop certificate tries in turn until one's executed trajectory passes the check
#: (the env counts collisions at env steps only; the check's 4 points per step also catch a link sweeping through
#: an obstacle between steps, which a wider clearance or another initialisation seed often avoids).
CLOSED_LOOP_VARIANTS: tuple[dict[str, Any], ...] = ({}, {"safety_clearance": 0.15}, {"safety_margin": 0.4},
                                                    {"seed": 1})


def closed_loop_certificate(instance: Instance, env_kwargs: dict[str, Any] | None = None, max_steps: int = 200,
                            seed: int = 0, check_resolution: int = 4,
                            variants: tuple[dict[str, Any], ...] | None = None, **options: Any) -> TrajectoryCheck:
    """The closed-loop certificate: the trajectory the env executed under the (replanning) planner policy,
    checked exactly by :func:`redundant_avoid_env.planning.check_trajectory` against the instance (obstacles
    moved by the env's rule, ``check_resolution`` points per env step, the env's speed limit and goal tolerance).
    Its ``feasible`` proves the instance solvable: the check does not trust the env's or the policy's verdict.

    ``variants`` (default: one run with ``options``): planner settings (``seed`` or any
    :func:`make_planner_policy` option) tried in turn over ``options`` until a trajectory passes; the first that
    passes is returned (each is a verified trajectory, so any one is a certificate), else the last check."""
    check = None
    for variant in variants or ({},):
        merged = {"seed": seed, **options, **variant}
        check = _closed_loop_once(instance, env_kwargs, max_steps, check_resolution, **merged)
        if check.feasible:
            break
    assert check is not None
    return check


def _closed_loop_once(instance: Instance, env_kwargs: dict[str, Any] | None, max_steps: int, check_resolution: int,
                      seed: int = 0, **options: Any) -> TrajectoryCheck:
    from redundant_avoid_env.config import EnvConfig

    kwargs = {k: v for k, v in (env_kwargs or {}).items() if k in _DYNAMICS_KEYS}
    defaults = EnvConfig()
    joints, _, _ = run_planner_on_instance(instance, kwargs, max_steps, seed, **options)
    return check_trajectory(
        joints, instance, link_lengths=kwargs.get("link_lengths", (2.0,) * 6),
        max_joint_speed=float(kwargs.get("max_joint_speed", defaults.max_joint_speed)),
        goal_tolerance=float(kwargs.get("goal_tolerance", defaults.goal_tolerance)),
        check_resolution=check_resolution,
        workspace_half_width=float(kwargs.get("workspace_half_width", defaults.workspace_half_width)),
        base_keepout=float(kwargs.get("base_keepout", defaults.base_keepout)))


def _certify_chunk(job: tuple[list[Instance], PlannerConfig, tuple[float, ...], dict[str, Any] | None, int, bool]
                   ) -> list[Certification]:
    instances, config, lengths, closed_loop_kwargs, max_steps, offline = job
    plans = certify(instances, config, lengths) if offline else [None] * len(instances)
    if closed_loop_kwargs is None:
        return [Certification(plan) for plan in plans]
    return [Certification(plan, closed_loop_certificate(instance, closed_loop_kwargs, max_steps,
                                                        check_resolution=config.check_resolution,
                                                        variants=CLOSED_LOOP_VARIANTS))
            for plan, instance in zip(plans, instances, strict=True)]


def certify_episodes(n_episodes: int, seed: int, env_kwargs: dict[str, Any] | None = None, n_envs: int = 64,
                     config: PlannerConfig | None = None, workers: int = 1, closed_loop: bool = True,
                     max_steps: int | None = None, offline: bool = True) -> list[Certification]:
    """The feasibility oracle on exactly the episodes of ``run_episodes(predict, n_episodes, seed, env_kwargs,
    n_envs)``, in its result order; over ``workers`` processes. Each episode gets the offline certificate
    (:func:`redundant_avoid_env.planning.certify`, generous budget; skipped with ``offline=False``, for a quick
    look) and, with ``closed_loop``, the closed-loop
    one (:func:`closed_loop_certificate`, at most ``max_steps`` env steps: ``env_kwargs["max_episode_steps"]``
    or 200). ``certification.feasible`` certifies an episode solvable (either certificate)."""
    kwargs = dict(env_kwargs or {})
    instances = episode_instances(n_episodes, seed, kwargs, n_envs)
    config = config or CERTIFY_CONFIG
    speed = kwargs.get("max_joint_speed")
    if speed is not None:
        config = config.with_(max_joint_speed=float(speed))
    for key in ("workspace_half_width", "base_keepout"):
        if key in kwargs:
            config = config.with_(**{key: float(kwargs[key])})
    lengths = tuple(kwargs.get("link_lengths", (2.0,) * 6))
    steps = int(max_steps if max_steps is not None else kwargs.get("max_episode_steps", 200))
    loop_kwargs = kwargs if closed_loop else None
    if not (offline or closed_loop):
        raise ValueError("certify_episodes needs offline or closed_loop (or both)")
    if workers <= 1:
        return _certify_chunk((instances, config, lengths, loop_kwargs, steps, offline))
    from concurrent.futures import ProcessPoolExecutor

    chunks = [instances[i::workers] for i in range(workers)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        jobs = [(chunk, config, lengths, loop_kwargs, steps, offline) for chunk in chunks]
        parts = list(pool.map(_certify_chunk, jobs))
    out: list[Certification] = [None] * len(instances)  # type: ignore[list-item]
    for i, part in enumerate(parts):
        out[i::workers] = part
    return out


def success_over_certified(success: NDArray[np.bool_], plans: list[Certification] | list[Plan]
                           ) -> dict[str, float | int]:
    """Raw success beside success over the certified-solvable episodes (``success`` in the same order); with
    :class:`Certification` entries also each certificate's own count (``certified_offline``,
    ``certified_closed_loop``: episodes that certificate alone certifies)."""
    success = np.asarray(success, dtype=bool)
    certified = np.array([plan.feasible for plan in plans], dtype=bool)
    if success.shape != certified.shape:
        raise ValueError(f"success has {success.shape[0]} episodes but plans {certified.shape[0]}")
    n_certified = int(certified.sum())
    return {
        "episodes": int(success.size),
        "certified": n_certified,
        "certified_rate": float(certified.mean()) if success.size else 0.0,
        "success": int(success.sum()),
        "success_rate": float(success.mean()) if success.size else 0.0,
        "success_on_certified": int((success & certified).sum()),
        "success_over_certified": float((success & certified).sum() / n_certified) if n_certified else 0.0,
        "success_on_uncertified": int((success & ~certified).sum()),
        **({"certified_offline": sum(c.offline_feasible for c in plans),
            "certified_closed_loop": sum(c.closed_loop_feasible for c in plans),
            "closed_loop_checked": sum(c.closed_loop is not None for c in plans)}
           if plans and all(isinstance(c, Certification) for c in plans) else {}),
    }
