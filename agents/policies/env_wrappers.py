"""Env wrappers a policy is trained and deployed under, by name (rl-baselines3-zoo's ``env_wrapper`` entry).

A run's ``config.json`` names its wrappers as ``"env_wrapper": {NAME: SETTINGS}``; training wraps the SB3 VecEnv
(:func:`wrap_vec_env`), and :func:`agents.policies.registry.resolve_policy` deploys the saved policy under the same
wrapper (:func:`wrap_policy`), with the env arguments the wrapper needs (:func:`wrapper_env_kwargs`). The
wrappers are the predictive safety shield (``"shield"``, settings :class:`agents.policies.shield.ShieldConfig`),
``"route"``, a distilled route network executed by the shield (:class:`agents.policies.route.RouteExecutor`), and
``"route_choice"``, a network scoring route options that the env's controller drives
(:class:`agents.policies.route_choice.ViaPoints`), or, followed by ``"shield"`` with ``inner_output: "command"``,
that the shield executes (the shield's env arguments, residual mode at full authority, then apply).
Run folders written before this entry existed hold ``"shield": SETTINGS``; :func:`env_wrapper_of` reads both.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from agents.policies.shield import ENV_KWARGS as SHIELD_ENV_KWARGS
from agents.policies.shield import ShieldConfig, ShieldedPolicy

__all__ = ["ENV_WRAPPERS", "EnvWrapper", "check_env_wrapper", "env_wrapper_of", "network_shape",
           "register_env_wrapper", "wrap_policy", "wrap_vec_env", "wrapper_env_kwargs"]


@dataclass(frozen=True)
class EnvWrapper:
    """One wrapper: the env arguments it sets, the action modes it goes with, how its settings are read, and how
    it wraps a training VecEnv and a deployed policy."""

    env_kwargs: Mapping[str, Any]
    action_modes: tuple[str, ...]
    settings: Callable[[Mapping[str, Any]], Any]  # the checked settings object, with .to_dict()
    vec_env: Callable[[Any, Any], Any]  # (SB3 VecEnv, settings) -> wrapped VecEnv
    policy: Callable[[Any, Any, Any], Any]  # (env, predict, settings) -> the policy deployed under the wrapper
    #: The network's (input, output) sizes under the wrapper, from its settings and the env's config (``None``: the
    #: env's observation and action sizes).
    network_shape: Callable[[Any, Any], tuple[int, int]] | None = None


ENV_WRAPPERS: dict[str, EnvWrapper] = {}


def register_env_wrapper(name: str, wrapper: EnvWrapper) -> None:
    if name in ENV_WRAPPERS:
        raise ValueError(f"env wrapper {name!r} is already registered")
    ENV_WRAPPERS[name] = wrapper


def check_env_wrapper(spec: Mapping[str, Mapping[str, Any] | None] | None) -> dict[str, dict[str, Any]] | None:
    """``{name: settings}`` with every name registered and its settings complete and checked (``None``: none)."""
    if not spec:
        return None
    unknown = sorted(set(spec) - set(ENV_WRAPPERS))
    if unknown:
        raise ValueError(f"env_wrapper: unknown wrappers {unknown}; known: {sorted(ENV_WRAPPERS)}")
    checked = {name: ENV_WRAPPERS[name].settings(settings or {}).to_dict() for name, settings in spec.items()}
    if "route_choice" in checked and len(checked) > 1:
        # The one composition: the shield executing the chosen route's command (its inner output a command).
        if list(checked) != ["route_choice", "shield"] or checked["shield"]["inner_output"] != "command":
            raise ValueError(f"env_wrapper: route_choice combines only with a shield after it whose inner_output "
                             f"is 'command' (the route's joint command), got {list(checked)} "
                             f"{checked.get('shield', {}).get('inner_output', '')}".rstrip())
        if checked["route_choice"].get("filter_top_k"):
            raise ValueError("env_wrapper: route_choice with filter_top_k acts without the shield (its check rolls "
                             "out the controller's command, which a shield would change)")
    return checked


def env_wrapper_of(config: Mapping[str, Any]) -> dict[str, dict[str, Any]] | None:
    """The checked wrappers of a run's ``config.json`` (``env_wrapper``, or a legacy ``shield`` entry)."""
    spec = config.get("env_wrapper")
    if spec is None and config.get("shield"):
        spec = {"shield": config["shield"]}
    if spec is not None and not isinstance(spec, Mapping):
        raise ValueError(f"config.json's env_wrapper must be an object {{name: settings}}, got {spec!r}")
    return check_env_wrapper(spec)


def wrapper_env_kwargs(spec: Mapping[str, Any] | None, action_mode: str | None = None) -> dict[str, Any]:
    """The env arguments the wrappers set; ``action_mode`` (if given) must be one each wrapper goes with."""
    kwargs: dict[str, Any] = {}
    for name in spec or {}:
        wrapper = ENV_WRAPPERS[name]
        if action_mode is not None and action_mode not in wrapper.action_modes:
            raise ValueError(f"env_wrapper {name} goes with action_mode {' or '.join(wrapper.action_modes)}, "
                             f"not {action_mode!r}")
        kwargs.update(wrapper.env_kwargs)
    return kwargs


def network_shape(spec: Mapping[str, Mapping[str, Any]] | None, env: Any, sizes: tuple[int, int]) -> tuple[int, int]:
    """The (input, output) sizes a network deployed under the wrappers ``spec`` in ``env`` must have: the env's
    observation and action ``sizes``, unless a wrapper feeds it something else (``route_choice`` reads its own
    features and gives one score per route option)."""
    for name, settings in (spec or {}).items():
        wrapper = ENV_WRAPPERS[name]
        if wrapper.network_shape is not None:
            from redundant_avoid_env.config import config_of

            return wrapper.network_shape(wrapper.settings(settings), config_of(env))
    return sizes


def wrap_vec_env(venv: Any, spec: Mapping[str, Mapping[str, Any]] | None) -> Any:
    for name, settings in (spec or {}).items():
        wrapper = ENV_WRAPPERS[name]
        venv = wrapper.vec_env(venv, wrapper.settings(settings))
    return venv


def wrap_policy(env: Any, predict: Any, spec: Mapping[str, Mapping[str, Any]] | None) -> Any:
    for name, settings in (spec or {}).items():
        wrapper = ENV_WRAPPERS[name]
        predict = wrapper.policy(env, predict, wrapper.settings(settings))
    return predict


def _shielded_vec_env(venv: Any, settings: ShieldConfig) -> Any:
    from agents.policies.shield_vec_env import ShieldedVecEnv  # needs Stable-Baselines3

    return ShieldedVecEnv(venv, settings)


register_env_wrapper("shield", EnvWrapper(env_kwargs=SHIELD_ENV_KWARGS, action_modes=("residual",),
                                          settings=ShieldConfig.from_dict, vec_env=_shielded_vec_env,
                                          policy=ShieldedPolicy))


def _route_vec_env(venv: Any, settings: Any) -> Any:
    raise ValueError("env_wrapper route deploys a distilled route network; it is trained by supervised "
                     "distillation (agents/training/route_distillation.py), not through a VecEnv")


def _route_settings(values: Mapping[str, Any]) -> Any:
    from agents.policies.route import RouteExecutor

    return RouteExecutor.from_dict(values)


def _route_policy(env: Any, predict: Any, settings: Any) -> Any:
    from agents.policies.route import executed_route

    return executed_route(env, predict, settings)


# A distilled route network: its output (the planner's waypoint command) executed by the shield
# (agents/policies/route.py); imported lazily, since the route labeller loads the planner.
register_env_wrapper("route", EnvWrapper(env_kwargs=SHIELD_ENV_KWARGS, action_modes=("residual",),
                                         settings=_route_settings, vec_env=_route_vec_env, policy=_route_policy))


def _route_choice_vec_env(venv: Any, settings: Any) -> Any:
    raise ValueError("env_wrapper route_choice deploys a route-choosing network; it is trained by supervised "
                     "distillation of rollout-labelled option values (agents/training/route_choice.py), not "
                     "through a VecEnv")


def _route_choice_settings(values: Mapping[str, Any]) -> Any:
    from agents.policies.route_choice import ViaPoints

    return ViaPoints.from_dict(values)


def _route_choice_policy(env: Any, predict: Any, settings: Any) -> Any:
    from agents.policies.route_choice import RouteChoicePolicy

    if settings.filter_top_k:  # test-time filtering: a stateful policy (episode_start)
        from agents.policies.route_filter import FilteredRouteChoicePolicy

        return FilteredRouteChoicePolicy(env, predict, settings)
    return RouteChoicePolicy(env, predict, settings)


def _route_choice_shape(settings: Any, config: Any) -> tuple[int, int]:
    from agents.policies.route_choice import chooser_input_size

    return chooser_input_size(settings, config), int(settings.n_options)


# A network that scores the route options (which side of the blocking obstacle, how wide) and the env's own
# controller driving the chosen one (agents/policies/route_choice.py): no planner, no shield.
register_env_wrapper("route_choice", EnvWrapper(env_kwargs={"action_mode": "joint_velocity",
                                                            "obstacle_side_features": True},
                                                action_modes=("joint_velocity",), settings=_route_choice_settings,
                                                vec_env=_route_choice_vec_env, policy=_route_choice_policy,
                                                network_shape=_route_choice_shape))
