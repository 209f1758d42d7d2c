"""One evaluation harness for every policy, as a library: ``evaluate(policy, episodes=..., seed=..., ...) -> report``.

::

    from agents.evaluation.harness import evaluate
    report = evaluate("baseline", episodes=5000, seed=0, controller="report")        # the report's Table 1
    report = evaluate("models/residual_ppo", episodes=2000, seed=123, protocol="strict", moving=True)
    print(report.to_markdown()); open("r.json", "w").write(report.to_json())

Two engines (``engine="auto"`` picks, :meth:`EvaluationSettings.engine_to_run`): ``rollout`` runs the baseline on
the batched rollouts of :mod:`redundant_avoid_env.evaluation` (Table 1 as the report counted it, and the report's
controller, whose unlimited joint speed the env would cap; it honours ``link_lengths`` only), split over
``workers`` processes; ``env`` runs any policy on the vector env, where sub-env ``i`` of ``n_envs`` is seeded
``seed + i`` and draws its episodes independently of what the policy does, so every policy meets exactly the same
episodes; with ``workers`` (default 1 on this engine) its sub-envs are split into blocks run in as many processes,
each episode's outcome the serial run's (:mod:`agents.evaluation.parallel`). ``protocol="report"`` on the env
engine is the ``random_report`` scenario (Table 1's distribution, unfiltered) under the strict metric. ``alpha``
defaults to 1.5 for random episodes (Table 1) and 1.0 for the named
scenarios. ``wall_seconds`` is the rollout only, ``total_seconds`` all of :func:`evaluate`. Success and collision
rates carry Wilson 95 % intervals.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.engines import (
    BASE_KEEPOUT,
    PARALLEL_MIN_EPISODES,
    EvaluationRun,
    RolloutJob,
    base_keepout,
    concatenate_results,
    default_workers,
    run_episodes,
    run_rollout,
    sample_strict,
    stack_instances,
)
from agents.evaluation.reports import (
    REPORT_TABLE1,
    markdown_metrics,
    markdown_scenarios,
    markdown_table1,
    rate_intervals,
    to_json,
    wilson_interval,
    write_text,
)
from redundant_avoid_env import validation
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.controller import ControllerConfig
from redundant_avoid_env.env import DEFAULT_SPEED_RANGE
from redundant_avoid_env.evaluation import EpisodeResults, episode_quota
from redundant_avoid_env.scenarios import (
    NAMED_SCENARIOS,
    RANDOM_FRAMES,
    REPORT_COLLISION_DISTANCE,
    REPORT_FRAMES,
    REPORT_TRIGGER_DISTANCE,
    StrictSampling,
    is_feasible,
    sample_report_instances,
)
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

__all__ = [
    "CONTROLLERS",
    "ENGINES",
    "PROTOCOLS",
    "SCENARIO_CHOICES",
    "EvaluationReport",
    "EvaluationRun",
    "EvaluationSettings",
    "episode_quota",
    "evaluate",
    "run_episodes",
    "wilson_interval",
]


PROTOCOLS = ("report", "strict")
CONTROLLERS = ("default", "report")
#: ``random``: a protocol's random instances; ``trap``: obstacles in the way (level 1, strict metric).
SCENARIO_CHOICES = ("random", "trap", "all", *NAMED_SCENARIOS)
#: The scenarios of seeded random episodes (the others are the named ones).
RANDOM_SCENARIOS = ("random", "trap")
MOVING_SPEED_RANGE = DEFAULT_SPEED_RANGE  # the env's default (the report's moving obstacles: 0.134, 0.17)
ENGINES = ("auto", "rollout", "env")
RANDOM_ALPHA = 1.5  # Table 1
NAMED_ALPHA = 1.0  # in every figure of the report
#: The env arguments that define a level's episodes (a policy's own env arguments never change them).
LEVEL_EPISODE_KEYS = ("scenario", "n_obstacles", "obstacle_speed_range", "obstacle_radius")
#: Env arguments the rollout engine honours (it has no env: only the arm).
ROLLOUT_ENV_KEYS = ("link_lengths",)




# ----------------------------------------------------------------------------------------------------------
# What to evaluate
# ----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EvaluationSettings:
    """The arguments of :func:`evaluate`, validated once (``ValueError`` naming the option)."""

    policy: Any = "baseline"  # a name, a path, or a ResolvedPolicy
    episodes: int = 5000
    seed: int = 0
    scenario: str = "random"
    protocol: str = "report"
    controller: str = "default"
    alpha: float | None = None
    constant_lambda: bool = False
    controller_options: Mapping[str, Any] = field(default_factory=dict)
    moving: bool = False
    frames: int | None = None
    workers: int | None = None
    engine: str = "auto"
    n_envs: int = 64
    trust_pickle: bool = False
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    certify: bool = False  # also run the planner's feasibility oracle on every episode
    env_id: str | None = None  # a registered level: its env arguments and episode length
    deterministic: bool | None = None  # a model's mean action (True), sampled (False), or its config's (None)
    # These sub-envs are rows (first, of total) of a larger run's batch: a sampled policy then draws its rows' noise
    # of that batch, so a run split into groups (scripts/heldout_levels.py) acts as the whole run would.
    row_window: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.deterministic is not None:
            if not isinstance(self.deterministic, bool):
                raise ValueError(f"deterministic must be true, false or None, got {self.deterministic!r}")
            from agents.policies.registry import ResolvedPolicy, registered_policies

            if isinstance(self.policy, ResolvedPolicy) or str(self.policy) in registered_policies():
                raise ValueError("deterministic (--deterministic) chooses how a model acts (its mean action or "
                                 f"samples); {self.policy_label!r} is not a model path")
        if self.env_id is not None:
            level = level_of(self.env_id)
            if (self.scenario, self.protocol, self.moving) != ("random", "report", False):
                raise ValueError("env_id (--env-id) fixes the episodes (its registered arguments): give no scenario, "
                                 "protocol or moving (--scenario/--protocol/--moving) with it")
            if self.engine == "rollout":
                raise ValueError("env_id (--env-id) runs on the env engine, not engine rollout")
            if self.frames is not None and self.frames != level.max_episode_steps:
                raise ValueError(f"frames (--frames) of {self.env_id} is its max_episode_steps "
                                 f"{level.max_episode_steps}, got {self.frames}")
            clash = sorted(set(self.env_kwargs) & set(level.kwargs))
            if clash:
                raise ValueError(f"env arguments {clash} are fixed by {self.env_id} ({level.kwargs})")
        for name, choices in (("scenario", SCENARIO_CHOICES), ("protocol", PROTOCOLS), ("controller", CONTROLLERS),
                              ("engine", ENGINES)):
            if getattr(self, name) not in choices:
                raise ValueError(f"{name} must be one of {choices}, got {getattr(self, name)!r}")
        for name in ("episodes", "n_envs", "frames", "workers"):
            if getattr(self, name) is not None or name in ("episodes", "n_envs"):
                validation.integer_in_range(name, getattr(self, name), 1)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        if self.row_window is not None:
            window = tuple(self.row_window)
            if len(window) != 2:
                raise ValueError(f"row_window must be (first, total), got {self.row_window!r}")
            first = validation.integer_in_range("row_window first", window[0], 0)
            total = validation.integer_in_range("row_window total", window[1], 1)
            if first + min(self.n_envs, self.episodes) > total:
                raise ValueError(f"row_window: rows {first}..{first + min(self.n_envs, self.episodes) - 1} do not fit "
                                 f"a batch of {total}")
            if (self.workers or 1) != 1:
                raise ValueError("row_window is one process's share of a split run: give no workers with it")
            object.__setattr__(self, "row_window", (first, total))  # frozen: stored as plain ints
        if self.alpha is not None:
            validation.number_in_range("alpha", self.alpha, 0.0, low_inclusive=True)
        if not self.is_baseline and (self.controller != "default" or self.constant_lambda):
            raise ValueError("controller/constant_lambda (--controller/--constant-lambda) configure the baseline only "
                             "(its analytic controller)")
        if self.engine == "rollout" and (self.scenario == "trap" or self.certify):
            raise ValueError("engine rollout runs the random and named scenarios; scenario trap and certify need the "
                             "env engine")
        if self.engine == "rollout" and not self.is_baseline:
            raise ValueError("engine rollout (--engine rollout) runs the baseline only; other policies need the env "
                             "engine")
        if self.engine == "rollout" and set(self.env_kwargs) - set(ROLLOUT_ENV_KEYS):
            raise ValueError(f"engine rollout takes only the env arguments {ROLLOUT_ENV_KEYS}, got "
                             f"{sorted(self.env_kwargs)}; use engine env")
        if self.controller_options and self.controller != "default":
            raise ValueError("controller_options (--controller-option) change the default controller only")
        try:
            ControllerConfig().with_(**dict(self.controller_options))
        except (ValueError, TypeError) as error:
            raise ValueError(f"controller_options (--controller-option): {error}") from None
        if self.constant_lambda and self.controller != "default":
            raise ValueError("constant_lambda (--constant-lambda) only applies to controller default (the report "
                             "controller's lambda is always the constant alpha)")
        if self.moving and not (self.scenario == "trap" or (self.scenario == "random" and self.protocol == "strict")):
            raise ValueError("moving (--moving) only applies to scenario trap, or random with protocol strict (the "
                             "report protocol's obstacles are static; named scenarios fix their own motion)")
        if self.certify and self.scenario not in RANDOM_SCENARIOS:
            raise ValueError("certify (--certify) applies to the random episodes of scenario random or trap")
        for key in ("scenario", "max_episode_steps", "obstacle_speed_range"):
            if key in self.env_kwargs:
                raise ValueError(f"env argument {key!r} is the evaluation's (scenario / frames / moving), not an "
                                 "env keyword of evaluate()")

    @property
    def is_random(self) -> bool:
        """Seeded random episodes (``random``, ``trap`` or a level), not the named scenarios."""
        return self.scenario in RANDOM_SCENARIOS or self.env_id is not None

    @property
    def protocol_label(self) -> str:
        if self.env_id is not None:
            return f"level {level_of(self.env_id).level} ({self.env_id}, strict metric)"
        if self.scenario == "trap":
            return "trap (strict metric)"
        return self.protocol if self.scenario == "random" else "strict (named scenario)"

    @property
    def is_baseline(self) -> bool:
        return self.policy == "baseline" or getattr(self.policy, "name", None) == "baseline"

    @property
    def policy_label(self) -> str:
        return str(self.policy) if isinstance(self.policy, (str, Path)) else str(getattr(self.policy, "name", "policy"))

    def engine_to_run(self) -> str:
        """``rollout``: the baseline on the batched rollouts (Table 1 as the report counted, or the report's
        controller, whose unlimited joint speed the env would cap); ``env``: any policy on the vector env."""
        if self.engine != "auto":
            return self.engine
        if self.scenario == "trap" or self.certify or self.env_id is not None:
            return "env"
        table1 = self.scenario == "random" and self.protocol == "report"
        rollout_ok = not set(self.env_kwargs) - set(ROLLOUT_ENV_KEYS)
        return "rollout" if self.is_baseline and rollout_ok and (table1 or self.controller == "report") else "env"

    def controller_config(self, scenario_is_random: bool) -> ControllerConfig:
        alpha = self.alpha if self.alpha is not None else (RANDOM_ALPHA if scenario_is_random else NAMED_ALPHA)
        if self.controller == "report":
            if scenario_is_random and self.protocol == "report":
                return ControllerConfig.report(alpha, trigger_distance=REPORT_TRIGGER_DISTANCE,
                                               obstacle_radius=REPORT_COLLISION_DISTANCE)
            return ControllerConfig.report(alpha)
        config = ControllerConfig()
        if self.constant_lambda:
            config = config.with_(lambda_mode="constant", alpha=alpha)
        return config.with_(**dict(self.controller_options))


@dataclass
class Evaluation:
    """What an engine returns: per-block results and whatever the JSON should also hold."""

    results: dict[str, EpisodeResults]  # "random" or one entry per named scenario
    wall_seconds: float
    extra: dict[str, Any] = field(default_factory=dict)


def level_of(env_id: str) -> Any:
    """The registered level :class:`~redundant_avoid_env.Level` of ``env_id`` (``ValueError`` naming the
    levels otherwise)."""
    from redundant_avoid_env import LEVELS

    if env_id not in LEVELS:
        raise ValueError(f"env_id must be one of {tuple(LEVELS)}, got {env_id!r}")
    return LEVELS[env_id]


def run_baseline(s: EvaluationSettings) -> Evaluation:
    """The analytic controller under the batched rollouts."""
    arm = PlanarArm(*([tuple(s.env_kwargs["link_lengths"])] if "link_lengths" in s.env_kwargs else []))
    link_lengths = tuple(float(x) for x in arm.link_lengths)
    extra: dict[str, Any] = {}
    if s.scenario == "random":
        config = s.controller_config(scenario_is_random=True)
        frames = s.frames if s.frames is not None else RANDOM_FRAMES
        rng = np.random.default_rng(s.seed)
        workers = s.workers if s.workers is not None else default_workers(s.episodes)
        if s.protocol == "report":
            instances = sample_report_instances(rng, s.episodes, arm.n_joints)
            job = RolloutJob("report", link_lengths, config, instances, frames)
            # Kept as the report did, but counted: how many the strict protocol would have rejected.
            infeasible = ~is_feasible(arm, instances, StrictSampling(radius=REPORT_COLLISION_DISTANCE))
            extra["infeasible_instances"] = int(infeasible.sum())
        else:
            sampling = StrictSampling(speed_range=MOVING_SPEED_RANGE if s.moving else (0.0, 0.0))
            t0 = time.perf_counter()
            instances, rejected = sample_strict(rng, arm, sampling, s.episodes)
            extra["sampling_seconds"] = time.perf_counter() - t0
            extra["rejected_draws"] = rejected
            extra["infeasible_share"] = rejected / (rejected + s.episodes)
            extra["sampling"] = asdict(sampling)
            job = RolloutJob("strict", link_lengths, config, instances, frames, base_keepout(instances))
        t0 = time.perf_counter()
        results = run_rollout(job, workers)
        wall = time.perf_counter() - t0
        extra.update(frames=frames, workers=workers, controller_config=asdict(config))
        return Evaluation({"random": results}, wall, extra)

    config = s.controller_config(scenario_is_random=False)
    frames = s.frames if s.frames is not None else REPORT_FRAMES
    names = list(NAMED_SCENARIOS) if s.scenario == "all" else [s.scenario]
    out: dict[str, EpisodeResults] = {}
    wall = 0.0
    for name in names:
        instance = stack_instances([NAMED_SCENARIOS[name]], name)
        job = RolloutJob("strict", link_lengths, config, instance, frames, base_keepout(instance))
        t0 = time.perf_counter()
        out[name] = run_rollout(job, 1)
        wall += time.perf_counter() - t0
    extra.update(frames=frames, workers=1, controller_config=asdict(config))
    return Evaluation(out, wall, extra)


def run_policy(s: EvaluationSettings) -> Evaluation:
    """Any policy on the vector env: the same seeded episodes for all (see the module docstring).

    ``protocol="report"`` runs the env's ``random_report`` scenario: the Table-1 distribution, unfiltered, scored
    with the strict metric (exact segment clearance, success on first arrival).
    """
    from agents.evaluation.parallel import run_episodes_parallel
    from agents.policies.registry import ResolvedPolicy, resolve_policy

    policy = s.policy if isinstance(s.policy, ResolvedPolicy) else resolve_policy(
        s.policy, s.seed, trust_pickle=s.trust_pickle, deterministic=s.deterministic)
    policy_env_kwargs = dict(policy.env_kwargs)
    if s.is_baseline:
        policy_env_kwargs["controller"] = s.controller_config(scenario_is_random=s.scenario == "random")
    extra: dict[str, Any] = {"policy_name": policy.name, **({"deterministic": s.deterministic}
                                                            if s.deterministic is not None else {}),
                             "policy_env_kwargs": {k: v for k, v in policy_env_kwargs.items() if k != "controller"}}
    if s.env_id is not None:
        level = level_of(s.env_id)
        frames = level.max_episode_steps
        # The level defines its episodes whatever the policy was trained on (a model's config may carry its
        # training scenario or obstacle speeds): the env's defaults, the caller's env arguments, the level's.
        from redundant_avoid_env.config import EnvConfig

        defaults = {name: getattr(EnvConfig(), name) for name in LEVEL_EPISODE_KEYS}
        episode_kwargs = {**defaults, **{k: v for k, v in s.env_kwargs.items() if k in LEVEL_EPISODE_KEYS},
                          **level.kwargs}
        blocks = {s.env_id: (episode_kwargs, s.episodes)}
    elif s.scenario == "random":
        frames = s.frames if s.frames is not None else RANDOM_FRAMES
        if s.protocol == "report":
            episode_kwargs: dict[str, Any] = {"scenario": "random_report"}
        else:
            speed = MOVING_SPEED_RANGE if s.moving else (0.0, 0.0)
            episode_kwargs = {"scenario": "random", "obstacle_speed_range": speed}
        blocks = {"random": (episode_kwargs, s.episodes)}
    elif s.scenario == "trap":
        frames = s.frames if s.frames is not None else RANDOM_FRAMES
        episode_kwargs = {"scenario": "trap_moving" if s.moving else "trap"}
        blocks = {"trap": (episode_kwargs, s.episodes)}
    else:
        frames = s.frames if s.frames is not None else REPORT_FRAMES
        names = list(NAMED_SCENARIOS) if s.scenario == "all" else [s.scenario]
        blocks = {name: ({"scenario": name}, 1) for name in names}
    out: dict[str, EpisodeResults] = {}
    wall = 0.0
    infeasible = 0
    # Split by sub-env blocks; the per-episode outcomes are the serial run's (agents/evaluation/parallel.py).
    env_workers = int(min(s.workers or 1, s.n_envs, s.episodes))
    for name, (episode_kwargs, n_episodes) in blocks.items():
        env_kwargs = {**policy_env_kwargs, **dict(s.env_kwargs), **episode_kwargs, "max_episode_steps": frames}
        run = (run_episodes(policy, n_episodes, s.seed, env_kwargs, n_envs=s.n_envs, row_window=s.row_window)
               if s.row_window is not None else
               run_episodes_parallel(run_episodes, policy, n_episodes, s.seed, env_kwargs, n_envs=s.n_envs,
                                     workers=env_workers))
        out[name] = run.results
        wall += run.wall_seconds
        infeasible += run.infeasible_draws
        if s.certify:
            from agents.policies.planner import certify_episodes, success_over_certified

            t0 = time.perf_counter()
            # Planning costs ~0.1-1 s an episode, so the oracle goes parallel from a few episodes on.
            workers = s.workers if s.workers is not None else default_workers(PARALLEL_MIN_EPISODES)
            plans = certify_episodes(n_episodes, s.seed, env_kwargs, n_envs=s.n_envs, workers=workers)
            extra["certified"] = success_over_certified(run.results.success, plans)
            extra["certified"]["oracle_seconds"] = time.perf_counter() - t0
    if s.env_id is not None or s.scenario == "trap" or (s.scenario == "random" and s.protocol == "strict"):
        extra["rejected_draws"] = infeasible
        extra["infeasible_share"] = infeasible / (infeasible + s.episodes)
    # Merged as the episodes' env is (a level model's own n_obstacles is also the level's).
    settings = RedundantAvoidVectorEnv(num_envs=1, **{**policy_env_kwargs, **dict(s.env_kwargs),
                                                      **episode_kwargs}).settings
    if s.env_id is not None:
        extra["sampling"] = {"env_id": s.env_id, "level": level_of(s.env_id).level,
                             "scenario": settings.scenario, "n_obstacles": settings.n_obstacles,
                             "obstacle_speed_range": list(settings.obstacle_speed_range)}
    elif s.scenario == "random" and s.protocol == "strict":
        extra["sampling"] = asdict(settings.sampling)
    elif s.scenario == "trap":
        extra["sampling"] = {"scenario": episode_kwargs["scenario"], "n_obstacles": settings.n_obstacles,
                             "obstacle_speed_range": list(settings.obstacle_speed_range) if s.moving else [0.0, 0.0]}
    if s.env_kwargs:
        extra["env_kwargs"] = dict(s.env_kwargs)
    extra.update(frames=frames, workers=env_workers, n_envs=min(s.n_envs, s.episodes), engine="env",
                 controller_config=asdict(settings.controller_config))
    return Evaluation(out, wall, extra)


# ----------------------------------------------------------------------------------------------------------
# The report
# ----------------------------------------------------------------------------------------------------------


@dataclass
class EvaluationReport:
    """An evaluation's results, its JSON record and its Markdown text."""

    results: dict[str, EpisodeResults]
    record: dict[str, Any]
    markdown: str

    @property
    def summary(self) -> dict[str, Any]:
        return {k: v for k, v in self.record.items() if k in ("episodes", "success_rate", "collision_rate",
                                                             "not_reached_rate", "table", "success_rate_ci95",
                                                             "collision_rate_ci95")}

    @property
    def success_rate(self) -> float:
        return float(self.record["success_rate"])

    @property
    def success_interval(self) -> tuple[float, float]:
        """Wilson 95 % interval of the success rate."""
        lo, hi = self.record["success_rate_ci95"]
        return float(lo), float(hi)

    def to_markdown(self) -> str:
        return self.markdown

    def to_json(self) -> str:
        """Strict JSON (non-finite numbers as ``null``)."""
        return to_json(self.record)

    def write(self, json_path: str | Path | None = None, markdown_path: str | Path | None = None) -> None:
        write_text(None if markdown_path is None else Path(markdown_path), self.markdown)
        write_text(None if json_path is None else Path(json_path), self.to_json())


def build_report(s: EvaluationSettings, evaluation: Evaluation) -> EvaluationReport:
    combined = concatenate_results(list(evaluation.results.values()))
    summary = combined.summary()
    config = {
        "policy": s.policy_label,
        "scenario": s.scenario if s.env_id is None else level_of(s.env_id).kwargs.get("scenario", "random"),
        "env_id": s.env_id,
        "protocol": s.protocol_label,
        "episodes_requested": s.episodes if s.is_random else None,
        "seed": s.seed,
        "controller": s.controller,
        "alpha": evaluation.extra["controller_config"]["alpha"],
        "constant_lambda": s.constant_lambda,
        "moving": s.moving,
        "frames": evaluation.extra["frames"],
        "workers": evaluation.extra["workers"],
        "controller_config": evaluation.extra["controller_config"],
    }
    for key in ("sampling", "engine", "n_envs", "policy_name", "policy_env_kwargs", "env_kwargs", "deterministic"):
        if key in evaluation.extra:
            config[key] = evaluation.extra[key]
    config.setdefault("engine", "rollout")
    if s.scenario == "random" and s.protocol == "strict":
        config["base_keepout_margin"] = BASE_KEEPOUT
    record: dict[str, Any] = dict(summary)
    record.update(rate_intervals(summary))
    record["config"] = config
    if "infeasible_share" in evaluation.extra:
        record["infeasible_share"] = evaluation.extra["infeasible_share"]
        record["rejected_draws"] = evaluation.extra["rejected_draws"]
    if "infeasible_instances" in evaluation.extra:
        record["infeasible_instances"] = evaluation.extra["infeasible_instances"]
        record["infeasible_instance_share"] = evaluation.extra["infeasible_instances"] / summary["episodes"]
    with_report = s.scenario == "random" and s.protocol == "report" and s.env_id is None
    if with_report:
        record["report_table1"] = {key: {"count": c, "percent": p} for key, (c, p) in REPORT_TABLE1.items()}
    if "certified" in evaluation.extra:
        record["certified"] = evaluation.extra["certified"]
    if not s.is_random:
        record["scenarios"] = {name: r.summary() | {"final_distance": float(r.final_distance[0]),
                                                    "steps_to_goal": int(r.steps_to_goal[0])}
                               for name, r in evaluation.results.items()}
    record["wall_seconds"] = evaluation.wall_seconds
    if "sampling_seconds" in evaluation.extra:
        record["sampling_seconds"] = evaluation.extra["sampling_seconds"]

    alpha_note = f", alpha {config['alpha']}" if s.controller == "report" or s.constant_lambda else ""
    label = s.policy_label
    if s.is_random:
        moving = ", moving obstacles" if s.moving else ""
        where = s.env_id if s.env_id is not None else s.scenario
        title = (f"## {label} ({s.controller} controller{alpha_note}) — {where}, {s.protocol_label} protocol"
                 f"{moving}: {summary['episodes']} episodes x {config['frames']} frames, seed {s.seed}")
    else:
        title = (f"## {label} ({s.controller} controller{alpha_note}) — named scenario"
                 f"{'s' if s.scenario == 'all' else ''}, strict metrics, {config['frames']} frames")
    lines = [title, ""]
    if not s.is_random:
        lines += markdown_scenarios(evaluation.results) + [""]
    lines += markdown_table1(summary, with_report) + [""] + markdown_metrics(summary) + [""]
    if "infeasible_share" in record:
        rejected = record["rejected_draws"]
        sampling = f" (sampling {record['sampling_seconds']:.2f} s)" if "sampling_seconds" in record else ""
        lines.append(f"Infeasible draws rejected: {rejected} / {rejected + summary['episodes']} "
                     f"= {100 * record['infeasible_share']:.2f} %{sampling}")
    if "infeasible_instances" in record:
        lines.append(f"Infeasible instances by the strict criteria (kept, as the report did): "
                     f"{record['infeasible_instances']} / {summary['episodes']} "
                     f"= {100 * record['infeasible_instance_share']:.2f} %")
    if "certified" in record:
        c = record["certified"]
        each = (f" (offline plan {c['certified_offline']}, closed-loop planner trajectory "
                f"{c['certified_closed_loop']})" if "certified_offline" in c else "")
        lines.append(f"Feasibility oracle (planner, generous budget): {c['certified']} / {c['episodes']} episodes "
                     f"certified solvable ({100 * c['certified_rate']:.2f} %){each}; success over certified "
                     f"{100 * c['success_over_certified']:.2f} % (raw {100 * c['success_rate']:.2f} %), "
                     f"{c['oracle_seconds']:.0f} s")
    lines.append(f"Rollout wall time: {evaluation.wall_seconds:.2f} s ({config['workers']} worker"
                 f"{'s' if config['workers'] > 1 else ''})")
    return EvaluationReport(evaluation.results, record, "\n".join(lines))


def evaluate(
    policy: Any = "baseline",
    episodes: int = 5000,
    seed: int = 0,
    *,
    scenario: str = "random",
    protocol: str = "report",
    controller: str = "default",
    alpha: float | None = None,
    constant_lambda: bool = False,
    controller_options: Mapping[str, Any] | None = None,
    moving: bool = False,
    frames: int | None = None,
    workers: int | None = None,
    engine: str = "auto",
    n_envs: int = 64,
    trust_pickle: bool = False,
    certify: bool = False,
    env_id: str | None = None,
    deterministic: bool | None = None,
    row_window: tuple[int, int] | None = None,
    **env_kwargs: Any,
) -> EvaluationReport:
    """Evaluate ``policy`` (a registered name, a policy path, or a :class:`~agents.policies.registry.ResolvedPolicy`) on
    seeded episodes; see the module docstring for what runs. Extra keywords are env arguments (e.g.
    ``link_lengths``, ``n_obstacles`` or a level's settings). ``trust_pickle`` allows loading an SB3 pickle.
    ``env_id``: a registered level (``RedundantAvoidLevel1-v0`` ...): its registered env arguments and
    ``max_episode_steps`` fix the episodes (scenario, protocol, moving and frames are then not given).
    ``deterministic``: a model path acts by its mean action (``True``) or samples its Gaussian from ``seed``
    (``False``); ``None`` takes its ``config.json``'s choice. ``workers``: processes of either engine.
    ``row_window=(first, total)``: these ``n_envs`` sub-envs are rows ``first, …`` of a split run's batch of
    ``total`` (one group of ``scripts/heldout_levels.py``), so a sampled policy draws the noise the whole run would."""
    started = time.perf_counter()
    settings = EvaluationSettings(policy, episodes, seed, scenario, protocol, controller, alpha, constant_lambda,
                                  dict(controller_options or {}), moving, frames, workers, engine, n_envs,
                                  trust_pickle, dict(env_kwargs), certify, env_id, deterministic, row_window)
    evaluation = (run_baseline if settings.engine_to_run() == "rollout" else run_policy)(settings)
    report = build_report(settings, evaluation)
    report.record["total_seconds"] = time.perf_counter() - started
    report.markdown += (f"\nTotal time (sampling, rollout, output; imports excluded): "
                        f"{report.record['total_seconds']:.2f} s")
    return report
