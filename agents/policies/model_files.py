"""Pickle-free policy files: the shared ``redundant-avoid/mlp-v1`` format, and the guarded door to SB3's pickles.

An ``mlp-v1`` policy is a folder holding ``config.json`` (``format``, ``env_id``, ``env_kwargs``, the layer sizes,
``activation`` "tanh" | "relu", the normaliser's ``observation_mean`` / ``observation_var`` / ``observation_clip``
/ ``epsilon``, the Gaussian's ``action_std`` (null in older files), ``output`` "clip" | "tanh" (absent in older
files: "clip"), ``log_std_head`` (true: ``log_std.weight`` / ``log_std.bias`` hold SAC's state-dependent log-std
on the last hidden layer), provenance; a ``train_ppo`` run folder adds its training record) and ``weights.safetensors``
(``layers.{i}.weight`` (out × in), ``layers.{i}.bias``). The action is ``clip(mlp(x), -1, 1)`` (``output`` "tanh":
``tanh(mlp(x))``) with ``x`` the normalised, clipped observation: the deterministic action of an SB3 PPO
``MlpPolicy`` (or, squashed, of a SAC actor) under a frozen ``VecNormalize``; a file whose ``deterministic`` is
false is deployed sampling (a ``log_std_head`` file ``tanh(mu + std(x) · z)``, :func:`squashed_gaussian_sampler`; else)
``N(mlp(x), action_std)`` from the evaluation's seed (:func:`gaussian_sampler`).
Loading reads JSON and safetensors only. SB3's own files are pickles: :func:`agents.policies.sb3_files.load_sb3` refuses
them unless ``trust_pickle=True``, and :func:`sb3_to_mlp` converts a trusted one once, for good.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from redundant_avoid_env import validation
from redundant_avoid_env.arrays import clip
from redundant_avoid_env.validation import json_safe

__all__ = [
    "ACTIVATIONS",
    "CONFIG_FILE",
    "FORMAT",
    "MLP_FORMAT_KEYS",
    "WEIGHTS_FILE",
    "OUTPUTS",
    "MlpPolicy",
    "check_sb3_zip",
    "gaussian_sampler",
    "is_mlp_folder",
    "load_mlp_policy",
    "save_mlp_policy",
    "squashed_gaussian_sampler",
    "sb3_action_std",
    "sac_to_mlp",
    "sb3_to_mlp",
]

FORMAT = "redundant-avoid/mlp-v1"
CONFIG_FILE = "config.json"
WEIGHTS_FILE = "weights.safetensors"
ACTIVATIONS = ("tanh", "relu")
#: How the last layer becomes an action in [-1, 1]: clipped (PPO's Gaussian mean) or squashed (SAC's actor).
OUTPUTS = ("clip", "tanh")
#: The keys of config.json that describe the policy file itself (what :meth:`MlpPolicy.format_config` and
#: :func:`save_mlp_policy` write), not the run or the composition around it.
MLP_FORMAT_KEYS = ("format", "observation_dim", "action_dim", "hidden_sizes", "activation", "observation_mean",
                   "observation_var", "observation_clip", "epsilon", "action_std", "output", "log_std_head",
                   "trained_by", "source")
#: SB3 SAC's clamp of its actor's log-std (stable_baselines3.sac.policies LOG_STD_MIN / LOG_STD_MAX).
LOG_STD_RANGE = (-20.0, 2.0)
#: Entries every SB3 ``model.save`` archive holds.
SB3_ZIP_ENTRIES = ("data", "policy.pth")
PICKLE_WARNING = (
    "is a Stable-Baselines3 file: model.zip holds cloudpickled entries and vecnormalize.pkl is a pickle, and "
    "unpickling a crafted file runs arbitrary code on this machine. Load it only if you trust where it came from: "
    "pass --trust-pickle (Python: trust_pickle=True), or convert it once into the pickle-free redundant-avoid/mlp-v1 "
    "format with `redundant-avoid convert --trust-pickle PATH`"
)


@dataclass
class MlpPolicy:
    """A deterministic MLP policy with optional observation normalisation (the ``mlp-v1`` format in memory).

    ``weights[i]`` is ``(out, in)`` and ``biases[i]`` ``(out,)``; hidden layers apply ``activation``. Calling it on
    ``(N, observation_dim)`` observations returns ``(N, action_dim)`` float32 actions in [-1, 1]; a wrong
    observation width is a ``ValueError``, never a broadcast error.
    """

    weights: list[NDArray[np.float32]]
    biases: list[NDArray[np.float32]]
    activation: str = "tanh"
    observation_mean: NDArray[np.float64] | None = None
    observation_var: NDArray[np.float64] | None = None
    observation_clip: float | None = None
    epsilon: float = 1e-8
    action_std: NDArray[np.float64] | None = None
    config: dict[str, Any] = field(default_factory=dict)
    output: str = "clip"
    #: SAC's state-dependent log-std head ``(action_dim, last hidden)`` and its bias, or ``None``.
    log_std_weight: NDArray[np.float32] | None = None
    log_std_bias: NDArray[np.float32] | None = None

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {self.activation!r}")
        if self.output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS}, got {self.output!r}")
        if (self.log_std_weight is None) != (self.log_std_bias is None):
            raise ValueError("log_std_weight and log_std_bias must be given together (or both null)")
        if not self.weights or len(self.weights) != len(self.biases):
            raise ValueError(f"need one bias per weight matrix and at least one layer, got {len(self.weights)} "
                             f"weights and {len(self.biases)} biases")
        self.weights = [np.asarray(w, dtype=np.float32) for w in self.weights]
        self.biases = [np.asarray(b, dtype=np.float32) for b in self.biases]
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.ndim != 2 or b.shape != (w.shape[0],):
                raise ValueError(f"layers.{i}: weight must be (out, in) and bias (out,), got {w.shape} and {b.shape}")
            if i and w.shape[1] != self.weights[i - 1].shape[0]:
                raise ValueError(f"layers.{i}.weight takes {w.shape[1]} inputs but layers.{i - 1} gives "
                                 f"{self.weights[i - 1].shape[0]}")
            if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
                raise ValueError(f"layers.{i} holds non-finite numbers")
        if (self.observation_mean is None) != (self.observation_var is None):
            raise ValueError("observation_mean and observation_var must be given together (or both null)")
        if self.observation_mean is not None:
            self.observation_mean = np.asarray(self.observation_mean, dtype=np.float64)
            self.observation_var = np.asarray(self.observation_var, dtype=np.float64)
            for name, value in (("observation_mean", self.observation_mean), ("observation_var", self.observation_var)):
                if value.shape != (self.observation_dim,) or not np.all(np.isfinite(value)):
                    raise ValueError(f"{name} must be {self.observation_dim} finite numbers, got shape {value.shape}")
            if np.any(self.observation_var < 0):
                raise ValueError("observation_var must be >= 0")
        if self.observation_clip is not None:
            validation.number_in_range("observation_clip", self.observation_clip, 0.0)
        validation.number_in_range("epsilon", self.epsilon, 0.0, low_inclusive=True)
        # The scale once, not per call (the same numbers as computing it in normalize, bit for bit).
        self._scale = (np.sqrt(self.observation_var + self.epsilon) if self.observation_var is not None else None)
        if self.log_std_weight is not None:
            self.log_std_weight = np.asarray(self.log_std_weight, dtype=np.float32)
            self.log_std_bias = np.asarray(self.log_std_bias, dtype=np.float32)
            hidden = self.weights[-1].shape[1]
            if (self.log_std_weight.shape != (self.action_dim, hidden) or self.log_std_bias.shape != (self.action_dim,)
                    or not np.all(np.isfinite(self.log_std_weight)) or not np.all(np.isfinite(self.log_std_bias))):
                raise ValueError(f"the log-std head must be finite, ({self.action_dim}, {hidden}) and "
                                 f"({self.action_dim},), got {self.log_std_weight.shape} and {self.log_std_bias.shape}")
            if self.output != "tanh":
                raise ValueError("a log-std head goes with output 'tanh' (a SAC actor)")
        if self.action_std is not None:
            self.action_std = np.asarray(self.action_std, dtype=np.float64)
            if (self.action_std.shape != (self.action_dim,) or not np.all(np.isfinite(self.action_std))
                    or np.any(self.action_std <= 0)):
                raise ValueError(f"action_std must be {self.action_dim} finite numbers > 0, got {self.action_std}")

    @property
    def observation_dim(self) -> int:
        return int(self.weights[0].shape[1])

    @property
    def action_dim(self) -> int:
        return int(self.weights[-1].shape[0])

    @property
    def hidden_sizes(self) -> list[int]:
        return [int(w.shape[0]) for w in self.weights[:-1]]

    def normalize(self, observation: NDArray[np.floating]) -> NDArray[np.float32]:
        obs = np.asarray(observation, dtype=np.float64)
        if self.observation_mean is not None:
            obs = (obs - self.observation_mean) / self._scale
            if self.observation_clip is not None:
                obs = clip(obs, -self.observation_clip, self.observation_clip)
        return obs.astype(np.float32)

    def _forward(self, observation: NDArray[np.floating]) -> tuple[NDArray[np.float32], NDArray[np.float32], bool]:
        """``(last layer's output, last hidden layer, single)`` for ``(N, D)`` or ``(D,)`` observations."""
        obs = np.asarray(observation)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        if obs.ndim != 2 or obs.shape[1] != self.observation_dim:
            raise ValueError(f"observations must have shape (N, {self.observation_dim}) for this policy, got "
                             f"{np.shape(observation)}")
        x = hidden = self.normalize(obs)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if i == last:
                hidden = x
            x = x @ w.T + b
            if i < last:
                x = np.tanh(x) if self.activation == "tanh" else np.maximum(x, 0.0)
        return x, hidden, single

    def __call__(self, observation: NDArray[np.floating]) -> NDArray[np.float32]:
        x, _, single = self._forward(observation)
        action = (np.tanh(x) if self.output == "tanh" else clip(x, -1.0, 1.0)).astype(np.float32)
        return action[0] if single else action

    def mean_and_log_std(self, observation: NDArray[np.floating]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """A SAC actor's Gaussian before the squash: ``(mu, log_std)``, each ``(N, action_dim)``, the log-std
        clamped to :data:`LOG_STD_RANGE` as SB3 does. ``ValueError`` without a log-std head."""
        if self.log_std_weight is None or self.log_std_bias is None:
            raise ValueError("this policy has no state-dependent log-std head (not a SAC actor)")
        x, hidden, _ = self._forward(np.atleast_2d(observation))
        log_std = np.clip(hidden @ self.log_std_weight.T + self.log_std_bias, *LOG_STD_RANGE)
        return x, log_std.astype(np.float32)

    def predict(self, observation: NDArray[np.floating], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
        """SB3's ``predict`` signature (always deterministic: the file holds the mean action only)."""
        return self(observation), None

    def format_config(self) -> dict[str, Any]:
        """The ``mlp-v1`` keys of ``config.json`` for this policy (without ``env_kwargs`` and provenance)."""
        return {
            "format": FORMAT,
            "observation_dim": self.observation_dim,
            "action_dim": self.action_dim,
            "hidden_sizes": self.hidden_sizes,
            "activation": self.activation,
            "observation_mean": None if self.observation_mean is None else self.observation_mean.tolist(),
            "observation_var": None if self.observation_var is None else self.observation_var.tolist(),
            "observation_clip": self.observation_clip,
            "epsilon": self.epsilon,
            "action_std": None if self.action_std is None else self.action_std.tolist(),
            "output": self.output,
            "log_std_head": self.log_std_weight is not None,
        }


# ----------------------------------------------------------------------------------------------------------
# mlp-v1 folders
# ----------------------------------------------------------------------------------------------------------


def read_json_object(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``; ``ValueError`` if it is not valid JSON or not an object."""
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path} is not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a JSON object, got {type(data).__name__}")
    return data


def write_json_atomic(path: Path, value: Any) -> Path:
    """Write ``value`` as indented JSON to ``path`` through a temporary file (never a half-written file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(value, indent=2, default=str) + "\n")
    tmp.replace(path)
    return path


def is_mlp_folder(path: str | Path) -> bool:
    """Whether ``path`` is a folder whose ``config.json`` declares the ``mlp-v1`` format."""
    config = Path(path) / CONFIG_FILE
    if not config.is_file():
        return False
    try:
        return read_json_object(config).get("format") == FORMAT
    except ValueError:
        return False


def _float_list(config: dict[str, Any], key: str, path: Path) -> NDArray[np.float64] | None:
    value = config.get(key)
    if value is None:
        return None
    if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{path}: {key} must be a list of numbers or null")
    return np.asarray(value, dtype=np.float64)


def load_mlp_policy(folder: str | Path) -> MlpPolicy:
    """The ``mlp-v1`` policy in ``folder`` (JSON + safetensors, no unpickling); ``ValueError`` naming the problem."""
    folder = Path(folder)
    config_path = folder / CONFIG_FILE
    if not config_path.is_file():
        raise ValueError(f"{folder}: no {CONFIG_FILE}; an {FORMAT} policy folder holds {CONFIG_FILE} and "
                         f"{WEIGHTS_FILE}")
    config = read_json_object(config_path)
    if config.get("format") != FORMAT:
        raise ValueError(f"{config_path}: format must be {FORMAT!r}, got {config.get('format')!r}")
    weights_path = folder / WEIGHTS_FILE
    if not weights_path.is_file():
        raise ValueError(f"{folder}: no {WEIGHTS_FILE} next to {CONFIG_FILE}")
    hidden = config.get("hidden_sizes")
    if not isinstance(hidden, list) or not all(isinstance(h, int) and not isinstance(h, bool) and h > 0
                                               for h in hidden):
        raise ValueError(f"{config_path}: hidden_sizes must be a list of positive integers, got {hidden!r}")
    try:
        from safetensors import SafetensorError
        from safetensors.numpy import load_file
    except ImportError:  # pragma: no cover - safetensors is in the train extra
        raise ImportError("loading an mlp-v1 policy needs safetensors: pip install 'redundant-avoid[train]'") from None
    try:
        tensors = load_file(str(weights_path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise ValueError(f"{weights_path} is not a valid safetensors file ({exc})") from None
    n_layers = len(hidden) + 1
    expected = {f"layers.{i}.{kind}" for i in range(n_layers) for kind in ("weight", "bias")}
    log_std_head = config.get("log_std_head", False)
    if not isinstance(log_std_head, bool):
        raise ValueError(f"{config_path}: log_std_head must be true or false, got {log_std_head!r}")
    if log_std_head:
        expected |= {"log_std.weight", "log_std.bias"}
    if set(tensors) != expected:
        raise ValueError(f"{weights_path}: expected tensors {sorted(expected)} for hidden_sizes {hidden}, got "
                         f"{sorted(tensors)}")
    clip = config.get("observation_clip")
    if clip is not None and (isinstance(clip, bool) or not isinstance(clip, (int, float))):
        raise ValueError(f"{config_path}: observation_clip must be a number or null, got {clip!r}")
    epsilon = config.get("epsilon", 1e-8)
    if isinstance(epsilon, bool) or not isinstance(epsilon, (int, float)):
        raise ValueError(f"{config_path}: epsilon must be a number, got {epsilon!r}")
    output = config.get("output", "clip")
    if output not in OUTPUTS:
        raise ValueError(f"{config_path}: output must be one of {OUTPUTS}, got {output!r}")
    policy = MlpPolicy(
        weights=[tensors[f"layers.{i}.weight"] for i in range(n_layers)],
        biases=[tensors[f"layers.{i}.bias"] for i in range(n_layers)],
        activation=config.get("activation", "tanh"),
        observation_mean=_float_list(config, "observation_mean", config_path),
        observation_var=_float_list(config, "observation_var", config_path),
        observation_clip=None if clip is None else float(clip),
        epsilon=float(epsilon),
        action_std=_float_list(config, "action_std", config_path),
        config=config,
        output=output,
        log_std_weight=tensors.get("log_std.weight") if log_std_head else None,
        log_std_bias=tensors.get("log_std.bias") if log_std_head else None,
    )
    for key, actual in (("observation_dim", policy.observation_dim), ("action_dim", policy.action_dim)):
        if config.get(key) != actual:
            raise ValueError(f"{config_path}: {key} is {config.get(key)!r} but the weights give {actual}")
    if policy.hidden_sizes != hidden:
        raise ValueError(f"{config_path}: hidden_sizes {hidden} but the weights give {policy.hidden_sizes}")
    if config.get("normalize") and policy.observation_mean is None:
        # A run trained with VecNormalize whose statistics were lost: its actions would be wrong.
        raise ValueError(f"{config_path}: the policy was trained with observation normalisation but holds no "
                         "observation_mean/observation_var")
    env_kwargs = config.get("env_kwargs", {})
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{config_path}: env_kwargs must be a JSON object, got {env_kwargs!r}")
    return policy


def save_mlp_policy(
    folder: str | Path,
    policy: MlpPolicy,
    env_kwargs: Mapping[str, Any],
    trained_by: str,
    source: str,
    env_id: str = "RedundantAvoid-v0",
    extra_config: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``policy`` into ``folder`` as ``mlp-v1``; ``extra_config`` (e.g. a run's training record) is kept in
    the same ``config.json`` under the format's keys. Returns the folder."""
    from safetensors.numpy import save_file

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tensors = {}
    for i, (w, b) in enumerate(zip(policy.weights, policy.biases, strict=True)):
        tensors[f"layers.{i}.weight"] = np.ascontiguousarray(w, dtype=np.float32)
        tensors[f"layers.{i}.bias"] = np.ascontiguousarray(b, dtype=np.float32)
    if policy.log_std_weight is not None and policy.log_std_bias is not None:
        tensors["log_std.weight"] = np.ascontiguousarray(policy.log_std_weight, dtype=np.float32)
        tensors["log_std.bias"] = np.ascontiguousarray(policy.log_std_bias, dtype=np.float32)
    save_file(tensors, str(folder / WEIGHTS_FILE), metadata={"format": FORMAT})
    config = {**dict(extra_config or {}), "env_id": env_id, "env_kwargs": json_safe(dict(env_kwargs)),
              **policy.format_config(), "trained_by": trained_by, "source": source}
    write_json_atomic(folder / CONFIG_FILE, config)
    policy.config = config
    return folder


# ----------------------------------------------------------------------------------------------------------
# Stable-Baselines3 files (pickles): checked without unpickling, loaded only with consent
# ----------------------------------------------------------------------------------------------------------


def check_sb3_zip(path: str | Path) -> Path:
    """``ValueError`` unless ``path`` is a zip archive with SB3's entries (checked without unpickling anything)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no model file at {path}")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path} is not a Stable-Baselines3 model: not a zip archive")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except zipfile.BadZipFile as exc:
        raise ValueError(f"{path} is not a Stable-Baselines3 model: {exc}") from None
    missing = [entry for entry in SB3_ZIP_ENTRIES if entry not in names]
    if missing:
        raise ValueError(f"{path} is not a Stable-Baselines3 model: the archive lacks {missing} "
                         f"(it holds {sorted(names)[:5]})")
    return path


def _normaliser_statistics(normalizer: Any) -> tuple[Any, Any, Any, float]:
    """``(mean, var, clip, epsilon)`` of a frozen ``VecNormalize`` that normalises observations (else ``None``s)."""
    if normalizer is not None and getattr(normalizer, "norm_obs", False):
        rms = normalizer.obs_rms
        return (np.asarray(rms.mean, dtype=np.float64), np.asarray(rms.var, dtype=np.float64),
                float(normalizer.clip_obs), float(normalizer.epsilon))
    return None, None, None, 1e-8


def _linear_stack(modules: Any, what: str) -> tuple[list[Any], list[Any], set[str]]:
    """The weights, biases and activations of a ``Sequential`` of ``Linear`` and ``Tanh`` / ``ReLU`` layers."""
    import torch as th

    weights, biases, activations = [], [], set()
    for module in modules:
        if isinstance(module, th.nn.Linear):
            weights.append(module.weight.detach().cpu().numpy())
            biases.append(module.bias.detach().cpu().numpy())
        elif isinstance(module, th.nn.Tanh):
            activations.add("tanh")
        elif isinstance(module, th.nn.ReLU):
            activations.add("relu")
        else:
            raise ValueError(f"layer {type(module).__name__} of the {what} is not part of {FORMAT}")
    if len(activations) > 1:
        raise ValueError(f"one activation for every hidden layer, got {sorted(activations)}")
    return weights, biases, activations


def sac_to_mlp(model: Any, normalizer: Any = None) -> MlpPolicy:
    """The deterministic action of an SB3 ``SAC`` ``MlpPolicy``, ``tanh(mu(latent_pi(x)))``, as an
    :class:`MlpPolicy` with ``output="tanh"``, and its state-dependent log-std head (for
    :func:`squashed_gaussian_sampler`)."""
    import torch as th

    actor = model.policy.actor
    if type(actor.features_extractor).__name__ != "FlattenExtractor":
        raise ValueError(f"only a FlattenExtractor converts to {FORMAT}, got {type(actor.features_extractor).__name__}")
    if getattr(actor, "use_sde", False) or not isinstance(actor.mu, th.nn.Linear):
        raise ValueError(f"only a SAC actor without gSDE converts to {FORMAT}")
    weights, biases, activations = _linear_stack(actor.latent_pi, "actor")
    weights.append(actor.mu.weight.detach().cpu().numpy())
    biases.append(actor.mu.bias.detach().cpu().numpy())
    mean, var, clip, epsilon = _normaliser_statistics(normalizer)
    return MlpPolicy(weights, biases, activations.pop() if activations else "relu", mean, var, clip, epsilon,
                     None, output="tanh", log_std_weight=actor.log_std.weight.detach().cpu().numpy(),
                     log_std_bias=actor.log_std.bias.detach().cpu().numpy())


def sb3_to_mlp(model: Any, normalizer: Any = None) -> MlpPolicy:
    """The deterministic actor of an SB3 ``PPO``/``A2C`` ``MlpPolicy`` (and its frozen ``VecNormalize``) as an
    :class:`MlpPolicy`: ``mlp_extractor.policy_net`` then ``action_net``; a ``SAC`` model goes to
    :func:`sac_to_mlp`. ``ValueError`` for other policies."""
    import torch as th

    if type(model).__name__ in ("SAC", "TQC"):  # TQC's actor is SAC's (sb3_contrib.tqc.policies.Actor)
        return sac_to_mlp(model, normalizer)
    policy = model.policy
    extractor = getattr(policy, "mlp_extractor", None)
    action_net = getattr(policy, "action_net", None)
    if extractor is None or not isinstance(action_net, th.nn.Linear):
        raise ValueError(f"only SB3 actor-critic MlpPolicy models convert to {FORMAT}, got {type(policy).__name__}")
    features = getattr(policy, "pi_features_extractor", policy.features_extractor)
    if type(features).__name__ != "FlattenExtractor":
        raise ValueError(f"only a FlattenExtractor converts to {FORMAT}, got {type(features).__name__}")
    if getattr(policy, "squash_output", False):
        raise ValueError(f"squashed (tanh) outputs are not part of {FORMAT}")
    weights, biases, activations = _linear_stack(extractor.policy_net, "policy net")
    weights.append(action_net.weight.detach().cpu().numpy())
    biases.append(action_net.bias.detach().cpu().numpy())
    mean, var, clip, epsilon = _normaliser_statistics(normalizer)
    return MlpPolicy(weights, biases, activations.pop() if activations else "tanh", mean, var, clip, epsilon,
                     sb3_action_std(policy))


def sb3_action_std(policy: Any) -> NDArray[np.float64] | None:
    """The std of an SB3 policy's state-independent Gaussian (``exp(log_std)``, DiagGaussian), else ``None``."""
    log_std = getattr(policy, "log_std", None)
    return None if log_std is None else np.exp(log_std.detach().cpu().numpy().astype(np.float64))


def gaussian_sampler(mean_action: Callable[[NDArray[np.float32]], NDArray[np.float32]],
                     action_std: NDArray[np.floating], seed: int, window: tuple[int, int] | None = None
                     ) -> Callable[[NDArray[np.float32]], NDArray[np.float32]]:
    """``observations -> clip(mean + std * z, -1, 1)``, ``z`` standard normal from ``default_rng(seed)``: the
    policy acting as PPO trained it (SB3 samples its Gaussian and clips the action to the box), reproducibly.

    ``window = (first, total)``: the batch is rows ``first, first + 1, …`` of a batch of ``total`` (one worker's
    block of a parallel evaluation): ``z`` is drawn for all ``total`` rows and this block's rows are kept, so
    each row meets the numbers it meets in the serial run."""
    rng = np.random.default_rng(seed)
    std = np.asarray(action_std, dtype=np.float64)

    def sample(observation: NDArray[np.float32]) -> NDArray[np.float32]:
        mean = np.asarray(mean_action(observation), dtype=np.float64)
        if window is None:
            z = rng.standard_normal(mean.shape)
        else:
            z = rng.standard_normal((window[1], *mean.shape[1:]))[window[0]:window[0] + mean.shape[0]]
        return np.clip(mean + std * z, -1.0, 1.0).astype(np.float32)

    return sample


def squashed_gaussian_sampler(policy: MlpPolicy, seed: int, window: tuple[int, int] | None = None
                              ) -> Callable[[NDArray[np.float32]], NDArray[np.float32]]:
    """``observations -> tanh(mu + exp(log_std) * z)``, ``z`` standard normal from ``default_rng(seed)``: a SAC
    actor acting as it was trained (SB3's squashed Gaussian), reproducibly; ``window`` as in
    :func:`gaussian_sampler`."""
    policy.mean_and_log_std(np.zeros((1, policy.observation_dim), np.float32))  # ValueError without the head
    rng = np.random.default_rng(seed)

    def sample(observation: NDArray[np.float32]) -> NDArray[np.float32]:
        mean, log_std = policy.mean_and_log_std(observation)
        mean, std = mean.astype(np.float64), np.exp(log_std.astype(np.float64))
        if window is None:
            z = rng.standard_normal(mean.shape)
        else:
            z = rng.standard_normal((window[1], *mean.shape[1:]))[window[0]:window[0] + mean.shape[0]]
        action = np.tanh(mean + std * z).astype(np.float32)
        return action[0] if np.asarray(observation).ndim == 1 else action

    return sample

