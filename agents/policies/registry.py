"""One policy resolver for every front end (evaluate, compare, ablation, record-video, demo, imitation).

A policy is named (``baseline``, ``look_ahead_filter``, ``random``, anything registered with
:func:`register_policy`) or a path: an ``mlp-v1`` folder (a shipped model, a finished ``train_ppo`` run, an RLlib
export), or, with ``trust_pickle=True`` only, a Stable-Baselines3 ``.zip`` / run folder.

:func:`resolve_policy` turns it into a :class:`ResolvedPolicy`: the env arguments the policy needs (its action
mode and, for a model, what it was trained with) and ``build(env) -> predict`` which makes the batched
``predict(observations (N, obs_dim)) -> actions (N, n_joints)`` for the env it will act in (so no joint count is
assumed: the arm is the env's). The episode set (scenario, obstacles, time limit) is the evaluation's, never the
policy's: every policy runs on the same episodes.

Registering a new policy is one line, here or in user code::

    register_policy("planner", "agents.policies.planner:PlannerPolicy", env_kwargs={"action_mode": "residual"})

The factory (an object or a ``"module:attr"`` string imported on first use) is called as ``factory(env)`` or,
if it takes a ``seed`` argument, ``factory(env, seed=seed)``; ``env`` is the (vector) env the policy acts in. It
returns a callable ``observations -> actions`` or an object with SB3's ``predict(obs, deterministic=True)``.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.policies.baseline import FULL_AUTHORITY_ENV_KWARGS
from agents.policies.env_wrappers import env_wrapper_of, network_shape, wrap_policy, wrapper_env_kwargs
from agents.policies.look_ahead_filter import ENV_KWARGS as LOOK_AHEAD_ENV_KWARGS
from redundant_avoid_env.task import ACTION_MODES

__all__ = [
    "ROW_WINDOW_ATTRIBUTE",
    "row_window",
    "POLICY_ENV_KEYS",
    "PolicyEntry",
    "PredictFn",
    "ResolvedPolicy",
    "as_predict",
    "register_policy",
    "registered_policies",
    "resolve_policy",
]

#: ``predict(observations (N, obs_dim)) -> actions (N, n)``.
PredictFn = Callable[[NDArray[np.float32]], NDArray[np.float32]]
#: Env arguments that belong to the policy (a model only works with the ones it was trained with).
POLICY_ENV_KEYS = ("action_mode", "residual_scale", "residual_gate", "controller", "max_joint_speed", "link_lengths",
                   "n_obstacles", "link_features", "obstacle_side_features", "max_ee_speed")


@dataclass(frozen=True)
class PolicyEntry:
    """A named policy: how to build it, the env arguments it needs and the action modes it can act in."""

    name: str
    factory: Any  # callable or "module:attr"
    env_kwargs: Mapping[str, Any]
    action_modes: tuple[str, ...]
    description: str = ""

    def load_factory(self) -> Callable[..., Any]:
        if isinstance(self.factory, str):
            module, _, attr = self.factory.partition(":")
            if not attr:
                raise ValueError(f"policy {self.name!r}: factory string must be 'module:attr', got {self.factory!r}")
            return getattr(importlib.import_module(module), attr)
        return self.factory


_REGISTRY: dict[str, PolicyEntry] = {}


def register_policy(name: str, factory: Any, env_kwargs: Mapping[str, Any] | None = None,
                    action_modes: Sequence[str] | None = None, description: str = "") -> None:
    """Make ``name`` a policy of every front end (see the module docstring). ``action_modes`` defaults to the
    ``action_mode`` of ``env_kwargs`` only (``residual`` if none is given)."""
    if not isinstance(name, str) or not name or "/" in name or name.endswith(".zip"):
        raise ValueError(f"policy name must be a non-empty word (not a path), got {name!r}")
    kwargs = dict(env_kwargs or {})
    kwargs.setdefault("action_mode", "residual")
    modes = tuple(action_modes) if action_modes is not None else (kwargs["action_mode"],)
    bad = [m for m in (*modes, kwargs["action_mode"]) if m not in ACTION_MODES]
    if bad:
        raise ValueError(f"action modes must be among {ACTION_MODES}, got {bad}")
    _REGISTRY[name] = PolicyEntry(name, factory, kwargs, modes, description)


def registered_policies() -> tuple[str, ...]:
    """The names :func:`resolve_policy` knows, in registration order."""
    return tuple(_REGISTRY)


def __getattr__(name: str) -> Any:
    if name == "POLICY_NAMES":  # always the current registry
        return registered_policies()
    raise AttributeError(name)


#: The attribute of a vector env that tells a policy built for it which rows of a larger batch it has: ``(first
#: row, rows of the whole batch)``, set by a parallel evaluation on each worker's env
#: (:mod:`agents.evaluation.parallel`). A policy that draws random numbers for its whole batch draws them for the
#: whole batch and keeps its rows, so a worker's rows act as in the serial run.
ROW_WINDOW_ATTRIBUTE = "policy_row_window"


def row_window(env: Any) -> tuple[int, int] | None:
    """``(first row, whole batch size)`` of a worker's env (:data:`ROW_WINDOW_ATTRIBUTE`), or ``None``."""
    window = getattr(env, ROW_WINDOW_ATTRIBUTE, None)
    return None if window is None else (int(window[0]), int(window[1]))


def as_predict(policy: Any) -> PredictFn:
    """A batched ``observations -> actions`` function from a callable or an SB3-style ``predict`` object.

    A stateful policy may define ``episode_start(mask)``: the harness calls it with a boolean ``(N,)`` mask of the
    sub-envs whose next observation starts an episode (all of them after the first reset), before it asks for
    their actions; the returned function keeps it as its ``episode_start`` attribute.
    """
    predict = getattr(policy, "predict", None)
    if callable(predict):
        def predict_fn(observation: NDArray[np.float32]) -> NDArray[np.float32]:
            out = predict(observation, deterministic=True)
            return np.asarray(out[0] if isinstance(out, tuple) else out, dtype=np.float32)
    elif callable(policy):
        def predict_fn(observation: NDArray[np.float32]) -> NDArray[np.float32]:
            return policy(observation)
    else:
        raise TypeError(f"a policy factory must return a callable or an object with predict(), got "
                        f"{type(policy).__name__}")
    episode_start = getattr(policy, "episode_start", None)
    if callable(episode_start):
        predict_fn.episode_start = episode_start  # type: ignore[attr-defined]
    return predict_fn


def _spaces(env: Any) -> tuple[int, int]:
    """``(observation width, number of joints)`` of a single or vector env."""
    obs_space = getattr(env, "single_observation_space", None) or env.observation_space
    act_space = getattr(env, "single_action_space", None) or env.action_space
    return int(np.prod(obs_space.shape)), int(act_space.shape[-1])


@dataclass
class ResolvedPolicy:
    """What a policy spec resolves to. ``build(env)`` returns its batched predict for that env."""

    name: str
    builder: Callable[[Any, int], PredictFn]
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    kind: str = "named"  # "named" or "model"
    source: str = ""

    def build(self, env: Any) -> PredictFn:
        return self.builder(env, self.seed)

    @property
    def predict(self) -> PredictFn:
        """``build`` for a default env with :attr:`env_kwargs` (built lazily, on the first batch it sees)."""
        cache: dict[str, PredictFn] = {}

        def predict(observation: NDArray[np.float32]) -> NDArray[np.float32]:
            if "fn" not in cache:
                from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

                env = RedundantAvoidVectorEnv(num_envs=1, **self.env_kwargs)
                cache["fn"] = self.build(env)
                env.close()
            return cache["fn"](observation)

        return predict


def _named(entry: PolicyEntry, seed: int, action_mode: str | None) -> ResolvedPolicy:
    env_kwargs = dict(entry.env_kwargs)
    if action_mode is not None and action_mode != env_kwargs["action_mode"]:
        if action_mode not in entry.action_modes:
            raise ValueError(f"policy {entry.name!r} acts in action_mode {entry.action_modes}, not {action_mode!r}")
        env_kwargs["action_mode"] = action_mode

    def builder(env: Any, seed: int) -> PredictFn:
        factory = entry.load_factory()
        try:
            takes_seed = "seed" in inspect.signature(factory).parameters
        except (TypeError, ValueError):
            takes_seed = False
        return as_predict(factory(env, seed=seed) if takes_seed else factory(env))

    return ResolvedPolicy(entry.name, builder, env_kwargs, seed, "named", entry.name)


def resolve_policy(spec: str | Path, seed: int = 0, *, action_mode: str | None = None,
                   trust_pickle: bool = False, deterministic: bool | None = None) -> ResolvedPolicy:
    """A registered name or the path of a policy (see the module docstring); ``ValueError`` with the fix.

    ``action_mode`` chooses the mode of a named policy that can act in several (``baseline``: residual with zero
    actions, or joint_velocity with :class:`agents.NullSpacePolicy`); a model keeps the one it was trained with.
    ``trust_pickle`` allows unpickling a Stable-Baselines3 file (only for files you trust). ``deterministic``:
    a model acts by its mean action (``True``) or samples its Gaussian from ``seed`` (``False``); ``None`` takes
    the ``deterministic`` of its ``config.json`` (``train_ppo --stochastic`` writes false), else ``True``.
    """
    if isinstance(spec, str) and spec in _REGISTRY:
        return _named(_REGISTRY[spec], seed, action_mode)
    path = Path(spec)
    if not path.exists():
        raise ValueError(f"policy must be one of {registered_policies()} or the path of a saved model (a policy "
                         f"folder or an SB3 .zip), got {str(spec)!r} (not found)")
    from agents.policies.model_files import WEIGHTS_FILE, load_mlp_policy, sb3_action_std
    from agents.policies.run_folder import RunFolder

    folder = path.parent if path.name == WEIGHTS_FILE else RunFolder.pickle_free_twin(path) or path
    if RunFolder(folder).is_policy():
        mlp = load_mlp_policy(folder)
        config = mlp.config
        name = folder.name
        predict_of_model: Callable[[], PredictFn] = lambda: mlp  # noqa: E731
        action_std = mlp.action_std
        # A SAC actor (with its state-dependent log-std head) samples its squashed Gaussian.
        squashed = mlp.log_std_weight is not None
        observation_dim = mlp.observation_dim
        action_dim = mlp.action_dim
        source = str(folder)
    else:
        from agents.policies.sb3_files import load_sb3

        model, normalizer, config = load_sb3(path, trust_pickle=trust_pickle)
        model_path = RunFolder.model_file(path)
        name = model_path.parent.name if model_path.name in (RunFolder.MODEL, RunFolder.BEST_MODEL) else model_path.stem
        observation_dim = int(np.prod(model.observation_space.shape))
        action_dim = int(np.prod(model.action_space.shape))
        source = str(model_path)
        action_std = sb3_action_std(model.policy)
        squashed = False

        def predict_of_model() -> PredictFn:
            def model_actions(observation: NDArray[np.float32]) -> NDArray[np.float32]:
                obs = normalizer.normalize_obs(observation) if normalizer is not None else observation
                action, _ = model.predict(obs, deterministic=True)
                return np.asarray(action, dtype=np.float32)

            return model_actions

    trained = dict(config.get("env_kwargs") or {})
    if "action_mode" not in trained and "action_mode" in config:
        trained["action_mode"] = config["action_mode"]
    if "action_mode" not in trained:
        if action_mode is None:
            raise ValueError(f"{spec}: no config.json with the model's action_mode next to it; pass the "
                             "--action-mode the model was trained with (or train it with train_ppo, which writes one)")
        trained["action_mode"] = action_mode
    elif action_mode is not None and action_mode != trained["action_mode"]:
        raise ValueError(f"{spec} was trained with action_mode={trained['action_mode']!r}, not {action_mode!r}")
    env_kwargs = {key: trained[key] for key in POLICY_ENV_KEYS if key in trained}
    if "obstacle_speed_range" in env_kwargs:
        env_kwargs["obstacle_speed_range"] = tuple(env_kwargs["obstacle_speed_range"])

    # Trained under env wrappers (the shield): deployed under them, with the env arguments they need.
    env_wrapper = env_wrapper_of(config)
    env_kwargs.update(wrapper_env_kwargs(env_wrapper))

    if deterministic is None:
        deterministic = config.get("deterministic", True)
        if not isinstance(deterministic, bool):
            raise ValueError(f"{source}: config.json's deterministic must be true or false, got {deterministic!r}")
    if not deterministic and action_std is None and not squashed:
        raise ValueError(f"{source} holds no action_std (exported before it was kept, or an SB3 SAC .zip), so it "
                         "can only act deterministically; export it with `redundant-avoid convert --trust-pickle`")

    def builder(env: Any, seed: int) -> PredictFn:
        predict = _model_builder(env)
        if not deterministic:
            from agents.policies.model_files import gaussian_sampler, squashed_gaussian_sampler

            predict = (squashed_gaussian_sampler(predict, seed, row_window(env)) if squashed
                       else gaussian_sampler(predict, action_std, seed, row_window(env)))
        return wrap_policy(env, predict, env_wrapper)

    def _model_builder(env: Any) -> PredictFn:
        env_obs, env_act = _spaces(env)
        if network_shape(env_wrapper, env, (env_obs, env_act)) != (observation_dim, action_dim):
            raise ValueError(
                f"{source}: the policy takes observations of size {observation_dim} and gives {action_dim} actions, "
                f"but the env has observations of size {env_obs} and {env_act} joints (policy env arguments "
                f"{env_kwargs}); pass the --action-mode the model was trained with, or evaluate it on the env "
                "it was trained for")
        return predict_of_model()

    return ResolvedPolicy(name, builder, env_kwargs, seed, "model", source)


# ----------------------------------------------------------------------------------------------------------
# The built-in policies: registered here, in the one place
# ----------------------------------------------------------------------------------------------------------


def _baseline(env: Any) -> Any:
    """Residual mode: zero residual (the controller exactly); joint_velocity: :class:`agents.NullSpacePolicy`."""
    from agents.policies.baseline import NullSpacePolicy, settings_of

    if settings_of(env).action_mode == "residual":
        n_joints = _spaces(env)[1]
        return lambda observation: np.zeros((np.shape(observation)[0], n_joints), dtype=np.float32)
    return NullSpacePolicy(env)


def _look_ahead_filter(env: Any) -> Any:
    from agents.policies.look_ahead_filter import LookAheadFilterPolicy

    return LookAheadFilterPolicy(env)


def _random(env: Any, seed: int = 0) -> PredictFn:
    rng = np.random.default_rng(seed)
    n_joints = _spaces(env)[1]
    window = row_window(env)

    def random_actions(observation: NDArray[np.float32]) -> NDArray[np.float32]:
        rows = np.shape(observation)[0]
        if window is None:
            return rng.uniform(-1.0, 1.0, (rows, n_joints)).astype(np.float32)
        return rng.uniform(-1.0, 1.0, (window[1], n_joints))[window[0]:window[0] + rows].astype(np.float32)

    return random_actions


register_policy("baseline", _baseline, {"action_mode": "residual"}, ("residual", "joint_velocity"),
                "the analytic null-space controller (residual mode, zero action)")
register_policy("look_ahead_filter", _look_ahead_filter, LOOK_AHEAD_ENV_KWARGS,
                description="the controller plus the hand-written one-step safety filter")
#: ``agents.policies.planner.ENV_KWARGS``, written out so that importing the registry does not load gtsam and the
#: planner.


def _planner(env: Any, seed: int = 0) -> Any:
    from agents.policies.planner import make_planner_policy
    from redundant_avoid_env.config import config_of

    config = config_of(env)
    policy, _ = make_planner_policy(seed, link_lengths=tuple(config.link_lengths),
                                    max_joint_speed=config.max_joint_speed,
                                    workspace_half_width=config.workspace_half_width,
                                    base_keepout=config.base_keepout)
    return policy


register_policy("random", _random, {"action_mode": "joint_velocity"}, ("joint_velocity", "residual"),
                "uniform joint velocities, seeded")
register_policy("planner", _planner, FULL_AUTHORITY_ENV_KWARGS,
                description="the GTSAM factor-graph planner, tracked through the residual action with the "
                "controller as the safety layer (agents/policies/planner.py)")


def _shield(env: Any) -> Any:
    from agents.policies.shield import ShieldedPolicy

    return ShieldedPolicy(env)


register_policy("shield", _shield, FULL_AUTHORITY_ENV_KWARGS, description="the controller under the predictive safety "
                "shield (agents/policies/shield.py)")


def _shield_noise(env: Any, seed: int = 0) -> Any:
    """The control for a stochastic policy under the shield: the controller plus seeded Gaussian residuals (std 0.5
    at the shield's inner scale 0.5, the exploration noise of the level-1 shielded PPO at the start of training)."""
    from agents.policies.model_files import gaussian_sampler
    from agents.policies.shield import ShieldedPolicy

    # _baseline in residual mode is the zero residual: the noise alone is the proposal's deviation.
    return ShieldedPolicy(env, gaussian_sampler(_baseline(env), np.full(_spaces(env)[1], 0.5), seed,
                                                row_window(env)))


register_policy("shield_noise", _shield_noise, FULL_AUTHORITY_ENV_KWARGS, description="the controller plus seeded "
                "Gaussian residuals (std 0.5) under the shield: what noise alone does under it")
