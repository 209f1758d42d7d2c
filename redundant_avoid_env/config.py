"""``EnvConfig``: the env's settings, validated once, shared by the single env, the vector env and the task.

``gym.make("RedundantAvoid-v0", **kwargs)`` and ``RedundantAvoidVectorEnv(num_envs, **kwargs)`` build one from
their keyword arguments (the field names below are the env's argument names); both also take a ready one::

    config = EnvConfig(action_mode="residual", n_obstacles=2, link_lengths=(3.0,) * 4)
    env = gym.make("RedundantAvoid-v0", config=config)
    venv = RedundantAvoidVectorEnv(num_envs=64, config=config.with_(scenario="moving"))

Every field is checked in ``__post_init__`` and normalized (numbers to ``float``, sequences to tuples,
``controller`` to a :class:`ControllerConfig` whose joint-speed limit is tied to ``max_joint_speed``), so two
configs that build the same env compare equal, hash alike and pickle as their fields. ``render_mode`` is not a
setting of the task: each env takes it apart.

The episodes under a config: :func:`check_options` checks ``reset`` options (no draw, no side effect) and
:func:`draw_instance` / :func:`draw_checked` draw the next instance of the config's scenario (both envs use them;
``redundant_avoid_env.env`` re-exports them).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces as gym_spaces

from . import validation
from .arm import PlanarArm
from .controller import ControllerConfig, NullSpaceController
from .end_effector import end_effector_action_dim
from .observation import ObservationLayout
from .rewards import REWARD_ARGUMENTS, RewardWeights, check_weight, reward_arguments
from .scenarios import (
    NAMED_SCENARIOS,
    REPORT_COLLISION_DISTANCE,
    Instance,
    Scenario,
    StrictSampling,
    get_scenario,
    scenario_names,
)
from .task import ACTION_MODES, DEFAULT_MAX_EE_SPEED, PROXIMITY_MARGIN, RESIDUAL_GATES, BatchedTask

__all__ = ["DEFAULT_SPEED_RANGE", "RESET_OPTION_KEYS", "EnvConfig", "check_options", "config_of",
           "draw_checked", "draw_instance", "make_controller_config", "scenario_code", "scenario_codes",
           "scenario_name"]

DEFAULT_SPEED_RANGE = (0.05, 0.2)  # the report's moving obstacles ran at 0.134 and 0.17 per frame


def make_controller_config(controller: ControllerConfig | dict[str, Any] | None, max_joint_speed: float
                           ) -> ControllerConfig:
    """The env's controller settings: the given ones, with the joint-speed limit tied to the action scale so
    that a zero residual reproduces the controller exactly."""
    if controller is None:
        config = ControllerConfig()
    elif isinstance(controller, ControllerConfig):
        config = controller
    elif isinstance(controller, dict):
        config = ControllerConfig().with_(**controller)
    else:
        raise ValueError(f"controller must be a ControllerConfig, a dict of its fields or None, got {controller!r}")
    return config.with_(max_joint_speed=min(config.max_joint_speed, max_joint_speed))


@dataclass(frozen=True)
@reward_arguments(after="workspace_half_width")
class EnvConfig:
    """The settings of ``RedundantAvoid-v0`` (the table of arguments is in :class:`~.env.RedundantAvoidEnv`).

    Derived, not fields: :attr:`arm` (:class:`PlanarArm` of ``link_lengths``), :attr:`sampling` (the strict
    protocol's :class:`StrictSampling`), :attr:`max_radius` (largest obstacle radius an episode can have),
    :attr:`reward_weights`, :attr:`observation_layout`.
    """

    scenario: str = "random"
    action_mode: str = "joint_velocity"
    residual_scale: float = 0.5
    controller: ControllerConfig | dict[str, Any] | None = None
    n_obstacles: int = 1
    obstacle_speed_range: tuple[float, float] = DEFAULT_SPEED_RANGE
    obstacle_radius: float = 0.5
    goal_tolerance: float = 0.1
    terminate_on_collision: bool = False
    max_joint_speed: float = 0.2
    link_lengths: tuple[float, ...] = (2.0,) * 6
    base_keepout: float = 1.0
    workspace_half_width: float = 15.0
    # (here: one float field per reward term, rewards.REWARD_TABLE, e.g. progress_weight: float = 1.0)
    residual_gate: str = "none"
    link_features: bool = False
    obstacle_side_features: bool = False
    max_ee_speed: float = DEFAULT_MAX_EE_SPEED
    proximity_margin: float = PROXIMITY_MARGIN

    arm: PlanarArm = field(init=False, repr=False, compare=False)
    sampling: StrictSampling = field(init=False, repr=False, compare=False)
    max_radius: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        # The checks (and their messages) of the env's constructor arguments.
        if self.residual_gate not in RESIDUAL_GATES:
            raise ValueError(f"residual_gate must be one of {RESIDUAL_GATES}, got {self.residual_gate!r}")
        put("link_features", validation.check_bool("link_features", self.link_features))
        put("obstacle_side_features", validation.check_bool("obstacle_side_features", self.obstacle_side_features))
        scenario = get_scenario(self.scenario)
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        n_obstacles = validation.integer_in_range("n_obstacles", self.n_obstacles, 0, 8)
        if n_obstacles < 1 <= scenario.min_obstacles:
            raise ValueError(f"n_obstacles must be >= 1 for the named scenario {self.scenario!r}, got {n_obstacles}")
        if n_obstacles < scenario.min_obstacles:  # e.g. level 2: 3 or more obstacles, all in the way
            raise ValueError(f"n_obstacles must be >= {scenario.min_obstacles} for scenario {self.scenario!r}, "
                             f"got {n_obstacles}")
        put("n_obstacles", n_obstacles)
        speed_lo, speed_hi = validation.ordered_pair("obstacle_speed_range", self.obstacle_speed_range, 0.0, 1.0)
        put("obstacle_speed_range", (speed_lo, speed_hi))
        put("terminate_on_collision", validation.check_bool("terminate_on_collision", self.terminate_on_collision))
        for name, low, high, low_inclusive in (
            ("residual_scale", 0.0, 2.0, False), ("obstacle_radius", 0.0, 3.0, False),
            ("goal_tolerance", 0.0, 2.0, False), ("max_joint_speed", 0.0, np.pi, False),
            ("base_keepout", 0.0, 10.0, True), ("workspace_half_width", 1.0, 1000.0, False),
            ("max_ee_speed", 0.0, 5.0, False), ("proximity_margin", 0.0, 5.0, False),
        ):
            put(name, validation.number_in_range(name, getattr(self, name), low, high, low_inclusive))
        arm = PlanarArm(self.link_lengths)  # validates link_lengths
        validation.check_link_lengths(arm.link_lengths)  # in range (D13)
        put("link_lengths", tuple(float(v) for v in arm.link_lengths))
        put("arm", arm)
        put("controller", make_controller_config(self.controller, self.max_joint_speed))
        for name in REWARD_ARGUMENTS:
            value = getattr(self, name)
            if isinstance(value, bool):  # a number to RewardWeights, but surely a mistake as an env argument
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
            check_weight(name, value)
            put(name, float(value))
        put("sampling", StrictSampling(n_obstacles=self.n_obstacles, radius=self.obstacle_radius,
                                       speed_range=self.obstacle_speed_range))
        # The scenario defined for this arm (named: its reach; random: enough reachable goals, D7), moving
        # obstacles starting inside the box they bounce in (D8).
        scenario.check(self)
        named_radius = max((float(np.max(i.radii)) for i in NAMED_SCENARIOS.values()), default=0.0)
        put("max_radius", max(self.obstacle_radius, named_radius, REPORT_COLLISION_DISTANCE))

    # -- derived -------------------------------------------------------------------------------------------
    @property
    def controller_config(self) -> ControllerConfig:
        """``controller`` (always a :class:`ControllerConfig` once validated)."""
        assert isinstance(self.controller, ControllerConfig)
        return self.controller

    @property
    def scenario_object(self) -> Scenario:
        """The registered :class:`~.scenarios.Scenario` named by ``scenario``."""
        return get_scenario(self.scenario)

    @property
    def n_joints(self) -> int:
        return self.arm.n_joints

    @property
    def action_dim(self) -> int:
        """Length of the action: ``n`` joints; ``end_effector`` mode: 2 (a planar end-effector velocity);
        ``end_effector_null_space``: ``2 + n`` (and a null-space joint velocity)."""
        return end_effector_action_dim(self.action_mode, self.n_joints)

    @property
    def reward_weights(self) -> RewardWeights:
        return RewardWeights(**{term: getattr(self, name) for name, term in REWARD_ARGUMENTS.items()})

    @property
    def observation_layout(self) -> ObservationLayout:
        return ObservationLayout.of(self)

    def spaces(self) -> tuple[gym_spaces.Box, gym_spaces.Box]:
        """The single env's ``(action_space, observation_space)`` (float32; the observation's finite bounds)."""
        low, high = self.observation_layout.bounds()
        return (gym_spaces.Box(-1.0, 1.0, (self.action_dim,), np.float32),
                gym_spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32))

    # -- building ------------------------------------------------------------------------------------------
    def with_(self, **changes: Any) -> EnvConfig:
        """A copy with ``changes`` (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_kwargs(self, plain: bool = False) -> dict[str, Any]:
        """The fields as env keyword arguments (``EnvConfig(**config.to_kwargs()) == config``); ``plain``: JSON
        types only (``controller`` as a dict of its fields, tuples as lists)."""
        kwargs = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}
        if plain:
            kwargs["controller"] = dataclasses.asdict(self.controller_config)
            kwargs["obstacle_speed_range"] = list(self.obstacle_speed_range)
            kwargs["link_lengths"] = list(self.link_lengths)
        return kwargs

    def make_task(self, n_envs: int) -> BatchedTask:
        """The :class:`~.task.BatchedTask` of ``n_envs`` episodes under these settings."""
        return BatchedTask(
            arm=self.arm,
            controller=NullSpaceController(self.arm, self.controller_config),
            n_envs=n_envs,
            n_obstacles=self.n_obstacles,
            action_mode=self.action_mode,
            max_joint_speed=self.max_joint_speed,
            residual_scale=self.residual_scale,
            goal_tolerance=self.goal_tolerance,
            terminate_on_collision=self.terminate_on_collision,
            reward_weights=self.reward_weights,
            workspace_half_width=self.workspace_half_width,
            base_keepout=self.base_keepout,
            max_radius=self.max_radius,
            residual_gate=self.residual_gate,
            link_features=self.link_features,
            obstacle_side_features=self.obstacle_side_features,
            max_ee_speed=self.max_ee_speed,
            proximity_margin=self.proximity_margin,
        )

    def draw_instance(self, rng: np.random.Generator, options: dict[str, Any] | None) -> tuple[Instance, int]:
        """:func:`draw_instance` under these settings."""
        return draw_instance(self, rng, options)

    def check_options(self, options: dict[str, Any] | None) -> tuple[str, dict[str, np.ndarray]]:
        """:func:`check_options` under these settings (no draw, no side effect)."""
        return check_options(self, options)

    def __reduce__(self) -> tuple[Any, ...]:
        # The fields only: the derived arm (GTSAM objects) and sampling are rebuilt on unpickling.
        return (_from_kwargs, (self.to_kwargs(),))


def _from_kwargs(kwargs: dict[str, Any]) -> EnvConfig:
    return EnvConfig(**kwargs)


def config_of(env: Any) -> EnvConfig:
    """The :class:`EnvConfig` behind ``env``.

    ``env`` may be the config itself, a ``RedundantAvoidEnv``, any Gymnasium wrapper of one, a Gymnasium
    ``VectorEnv`` (anything with ``config`` or ``get_attr``) or a Stable-Baselines3 ``VecEnv`` (also wrapped,
    e.g. in ``VecNormalize``).
    """
    if isinstance(env, EnvConfig):
        return env
    for candidate in (env, getattr(env, "unwrapped", None), getattr(env, "venv", None)):
        config = getattr(candidate, "config", None) if candidate is not None else None
        if isinstance(config, EnvConfig):
            return config
    get_attr = getattr(env, "get_attr", None)
    if callable(get_attr):
        # SB3 VecEnv.get_attr(name, indices=None) and gymnasium VectorEnv.get_attr(name) both return one value
        # per sub-env; the sub-envs of one vector env share their settings.
        try:
            values = get_attr("config")
        except AttributeError:
            values = None
        if values is not None and len(values) and isinstance(values[0], EnvConfig):
            return values[0]
    env_method = getattr(env, "env_method", None)
    if callable(env_method):
        try:
            values = env_method("get_wrapper_attr", "config", indices=[0])
        except AttributeError:
            values = None
        if values and isinstance(values[0], EnvConfig):
            return values[0]
    raise TypeError(
        f"cannot find the settings of a RedundantAvoidEnv behind {type(env).__name__}: pass a RedundantAvoidEnv "
        "(e.g. gym.make('RedundantAvoid-v0')), a wrapper of one, a vector env of them or its EnvConfig"
    )


def build_config(config: EnvConfig | None, settings: dict[str, Any]) -> EnvConfig:
    """An env constructor's settings: ``config``, or ``EnvConfig(**settings)``; ``TypeError`` for both or for
    an unknown argument (as a constructor with those named arguments would raise)."""
    if config is not None:
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig or None, got {config!r}")
        if settings:
            raise TypeError(f"give either config or the env arguments {sorted(settings)}, not both")
        return config
    names = {f.name for f in dataclasses.fields(EnvConfig) if f.init}
    unknown = sorted(set(settings) - names)
    if unknown:
        # Python's own wording for the first one: clients that retry without an argument the env does not take
        # (TorchRL's GymEnv drops ``frameskip`` so) parse "got an unexpected keyword argument 'NAME'".
        raise TypeError(f"__init__() got an unexpected keyword argument {unknown[0]!r}"
                        + (f" (and {unknown[1:]})" if len(unknown) > 1 else "")
                        + f"; the env's arguments are {sorted(names)}")
    return EnvConfig(**settings)


# -- the scenario in ``info``: an integer code ------------------------------------------------------------------
# ``info["scenario"]`` is the scenario's index among the registered names (registration order: the built-in ones
# first, always with the same codes; the envs' ``metadata["scenarios"]``), so that every info value is a number
# (clients that batch ``info`` into tensors, such as TorchRL's info reader, take no strings).
def scenario_codes() -> tuple[str, ...]:
    """The scenario names in code order (``scenario_codes()[info["scenario"]]`` is the episode's scenario)."""
    return scenario_names()


def scenario_code(name: str) -> int:
    """The integer code of the registered scenario ``name``."""
    names = scenario_names()
    if name not in names:
        raise ValueError(f"scenario must be one of {names}, got {name!r}")
    return names.index(name)


def scenario_name(code: Any) -> str:
    """The scenario name of ``info["scenario"]`` (an integer code, a numpy scalar or an array of one element)."""
    names = scenario_names()
    value = np.asarray(code)
    if value.size != 1 or not np.issubdtype(value.dtype, np.integer) or not 0 <= int(value) < len(names):
        raise ValueError(f"code must be an integer scenario code in [0, {len(names) - 1}], got {code!r}")
    return names[int(value)]


# -- reset options and the episode's instance ---------------------------------------------------------------
RESET_OPTION_KEYS = ("scenario", "q0", "goal", "centers", "velocities", "radii")


def draw_instance(config: EnvConfig, rng: np.random.Generator, options: dict[str, Any] | None
                  ) -> tuple[Instance, int]:
    """The next episode's instance under ``config`` from ``rng``, as modified by ``reset`` ``options``; and the
    number of infeasible draws rejected (0 for named scenarios).

    Options are checked in full (:func:`check_options`) before ``rng`` is touched, so a rejected reset leaves the
    episode stream as if it had not been called."""
    return draw_checked(config, rng, *check_options(config, options))


def draw_checked(config: EnvConfig, rng: np.random.Generator, scenario: str, pins: dict[str, np.ndarray]
                 ) -> tuple[Instance, int]:
    """:func:`draw_instance` for options already checked: ``(scenario, pins)`` from :func:`check_options` (the
    envs check every row's options first, then draw, so each reset checks them once)."""
    instance, rejected = get_scenario(scenario).sample(rng, config, pins)
    fields = {
        "q0": instance.q0, "goal": instance.goal, "centers": instance.centers,
        "velocities": instance.velocities, "radii": instance.radii, **pins,
    }
    return Instance(**fields, name=str(scenario)), rejected


def check_options(config: EnvConfig, options: dict[str, Any] | None) -> tuple[str, dict[str, np.ndarray]]:
    """The episode's scenario and the pinned values of ``reset`` ``options`` under ``config``, or a
    ``ValueError`` naming the option (no side effect: nothing is drawn)."""
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"options must be a dict or None, got {options!r}")
    options = dict(options or {})
    unknown = set(options) - set(RESET_OPTION_KEYS)
    if unknown:
        raise ValueError(f"unknown reset options {sorted(unknown)}; allowed: {RESET_OPTION_KEYS}")
    scenario_name = options.get("scenario", config.scenario)
    scenario = get_scenario(scenario_name, "options['scenario']")
    if config.n_obstacles < 1 <= scenario.min_obstacles:
        raise ValueError(f"options['scenario']={scenario_name!r} needs n_obstacles >= 1")
    if config.n_obstacles < scenario.min_obstacles:
        raise ValueError(f"options['scenario']={scenario_name!r} needs n_obstacles >= {scenario.min_obstacles}, "
                         f"got n_obstacles={config.n_obstacles}")
    if "scenario" in options:  # (the constructed scenario was checked at construction)
        scenario.check_reset(config, {}, start_pinned="q0" in options)
    pins = _parse_pins(config, options, scenario.obstacle_slots(config.n_obstacles))
    if pins or "scenario" in options:  # (the constructed scenario's obstacles were checked at construction)
        # A moving obstacle outside its bounce box would jump at its first reflection.
        validation.check_reset_motion(scenario.name, pins, scenario.fixed, config.workspace_half_width,
                                      config.obstacle_radius)
    return scenario.name, pins


def _parse_pins(config: EnvConfig, options: dict[str, Any], sampled_obstacles: int) -> dict[str, np.ndarray]:
    """The pinned parts of an instance, validated; obstacles not pinned keep ``sampled_obstacles``."""
    pins: dict[str, np.ndarray] = {}
    for key in ("q0", "goal", "centers", "velocities", "radii"):
        if key in options:
            pins[key] = validation.real_array(f"options[{key!r}]", options[key])  # no strings, bools, complex
    if "q0" in pins:
        pins["q0"] = config.arm.validate_q(pins["q0"], "options['q0']")
    if "goal" in pins:
        goal, reach = pins["goal"], config.arm.reach
        if goal.shape != (2,) or not np.all(np.isfinite(goal)) or np.any(np.abs(goal) > reach):
            # Beyond the reach the observation's goal/R would be clipped and no longer tell the goal.
            raise ValueError(
                f"options['goal'] must be 2 finite numbers with |x|, |y| <= reach ({reach}), "
                f"got {options['goal']!r}"
            )
    k = sampled_obstacles
    if "centers" in pins:
        centers = pins["centers"].reshape(0, 2) if pins["centers"].size == 0 else pins["centers"]
        if centers.ndim != 2 or centers.shape[1] != 2 or not np.all(np.isfinite(centers)):
            raise ValueError(f"options['centers'] must be finite with shape (K, 2), got shape {centers.shape}")
        if centers.shape[0] > config.n_obstacles:
            raise ValueError(f"options['centers'] has {centers.shape[0]} obstacles but n_obstacles="
                             f"{config.n_obstacles}")
        pins["centers"] = centers
        k = centers.shape[0]
        pins.setdefault("radii", np.full(k, config.obstacle_radius))
        pins.setdefault("velocities", np.zeros((k, 2)))
    if "velocities" in pins:
        velocities = pins["velocities"].reshape(0, 2) if pins["velocities"].size == 0 else pins["velocities"]
        if velocities.shape != (k, 2) or not np.all(np.isfinite(velocities)) or np.any(np.abs(velocities) > 1):
            raise ValueError(f"options['velocities'] must have shape ({k}, 2) with |components| <= 1.0, "
                             f"got shape {velocities.shape}")
        pins["velocities"] = velocities
    if "radii" in pins:
        radii = pins["radii"]
        if radii.shape != (k,) or not np.all(np.isfinite(radii)) or np.any(radii <= 0) or np.any(
            radii > config.max_radius
        ):
            # The observation reports radii up to max_radius: a larger one would be clipped there.
            raise ValueError(f"options['radii'] must have shape ({k},) with values in (0, {config.max_radius}], "
                             f"got {options['radii']!r}")
    return pins
