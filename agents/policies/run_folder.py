"""The run folder of ``train_ppo``: one type that knows where everything of a training run lives.

::

    runs/NAME/
        config.json            the training record (command, hyperparameters, env_kwargs, versions, ...) and,
                               once training ends, the redundant-avoid/mlp-v1 keys of the final policy
        weights.safetensors    the final policy, pickle-free (agents.policies.model_files)
        model.zip              SB3's own save (pickles), kept to resume training: the user's own file
        vecnormalize.pkl       SB3's VecNormalize statistics (pickle), likewise
        best/                  the best model by eval reward: config.json + weights.safetensors (+ SB3 files)
        checkpoints/           SB3 checkpoints rl_model_<N>_steps.zip + rl_model_vecnormalize_<N>_steps.pkl
        learning_curve.csv/png, evaluations.npz, progress*.csv, tb/

A run folder whose ``config.json`` holds the mlp-v1 keys is a policy folder: evaluating it unpickles nothing.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from agents.policies.model_files import CONFIG_FILE, WEIGHTS_FILE, is_mlp_folder, read_json_object, write_json_atomic

__all__ = ["RunFolder"]

_CHECKPOINT_RE = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps$")


class RunFolder:
    """A training run's folder (see the module docstring); paths are properties, nothing is created until written."""

    CONFIG = CONFIG_FILE
    WEIGHTS = WEIGHTS_FILE
    MODEL = "model.zip"
    BEST_MODEL = "best_model.zip"
    VECNORMALIZE = "vecnormalize.pkl"
    REPLAY_BUFFER = "replay_buffer.pkl"
    LEARNING_CURVE = "learning_curve.csv"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r})"

    # -- layout --------------------------------------------------------------------------------------------
    @property
    def config_path(self) -> Path:
        return self.path / self.CONFIG

    @property
    def model_path(self) -> Path:
        return self.path / self.MODEL

    @property
    def vecnormalize_path(self) -> Path:
        return self.path / self.VECNORMALIZE

    @property
    def weights_path(self) -> Path:
        return self.path / self.WEIGHTS

    @property
    def best(self) -> Path:
        return self.path / "best"

    @property
    def best_model_path(self) -> Path:
        return self.best / self.BEST_MODEL

    @property
    def checkpoints(self) -> Path:
        return self.path / "checkpoints"

    @property
    def learning_curve_path(self) -> Path:
        return self.path / self.LEARNING_CURVE

    def holds_run(self) -> bool:
        return self.config_path.is_file()

    def is_policy(self) -> bool:
        """Whether the folder is a pickle-free ``mlp-v1`` policy (a finished run, or an exported one)."""
        return is_mlp_folder(self.path) and self.weights_path.is_file()

    # -- config.json ---------------------------------------------------------------------------------------
    def read_config(self) -> dict[str, Any]:
        """``config.json`` (``{}`` if there is none); ``ValueError`` if it is not a JSON object."""
        return read_json_object(self.config_path) if self.config_path.is_file() else {}

    def write_config(self, config: dict[str, Any], folder: Path | None = None) -> Path:
        """Write ``config`` atomically as ``config.json`` of the run (or of ``folder``, e.g. ``best``)."""
        return write_json_atomic((folder or self.path) / self.CONFIG, config)

    # -- finding a run from one of its files ---------------------------------------------------------------
    @classmethod
    def of(cls, path: str | Path) -> RunFolder:
        """The run a path belongs to: the folder itself, or the folder of ``model.zip``, ``best/…`` or
        ``checkpoints/…`` (the nearest one up holding ``config.json``; else the file's folder)."""
        path = Path(path)
        if path.is_dir():
            return cls(path)
        for folder in (path.parent, path.parent.parent):
            if (folder / cls.CONFIG).is_file():
                return cls(folder)
        return cls(path.parent)

    @classmethod
    def find_config(cls, model_path: str | Path) -> Path | None:
        """The run's ``config.json`` for a model file: next to it, else one folder up (checkpoints/, best/)."""
        path = Path(model_path)
        for folder in (path.parent, path.parent.parent):
            if (folder / cls.CONFIG).is_file():
                return folder / cls.CONFIG
        return None

    @classmethod
    def model_file(cls, path: str | Path) -> Path:
        """An SB3 model file from a path: the ``.zip`` itself, ``model.zip`` of a folder, or ``PATH.zip``."""
        path = Path(path)
        if path.is_dir():
            path = path / cls.MODEL
        elif path.suffix != ".zip" and path.with_suffix(".zip").is_file():
            path = path.with_suffix(".zip")
        if not path.is_file():
            raise ValueError(f"no model at {path}: give a policy folder, a model .zip or a run folder holding "
                             f"{cls.MODEL}")
        return path

    @staticmethod
    def checkpoint_sibling(model_path: str | Path, kind: str) -> Path | None:
        """What SB3's ``CheckpointCallback`` saved with a checkpoint ``<prefix>_<N>_steps.zip``:
        ``<prefix>_<kind>_<N>_steps.pkl`` (``kind`` ``vecnormalize`` or ``replay_buffer``), if ``model_path`` is a
        checkpoint and the file exists."""
        path = Path(model_path)
        match = _CHECKPOINT_RE.match(path.stem)
        if not match:
            return None
        candidate = path.with_name(f"{match['prefix']}_{kind}_{match['steps']}_steps.pkl")
        return candidate if candidate.is_file() else None

    @classmethod
    def find_vecnormalize(cls, model_path: str | Path) -> Path | None:
        """The VecNormalize statistics of a model: ``<prefix>_vecnormalize_<N>_steps.pkl`` for a checkpoint
        ``<prefix>_<N>_steps.zip``, else ``vecnormalize.pkl`` in the model's folder."""
        path = Path(model_path)
        candidate = cls.checkpoint_sibling(path, "vecnormalize") or path.with_name(cls.VECNORMALIZE)
        return candidate if candidate.is_file() else None

    @classmethod
    def find_replay_buffer(cls, model_path: str | Path) -> Path | None:
        """The replay buffer saved with a model (``train --save-replay-buffer``, a pickle):
        ``<prefix>_replay_buffer_<N>_steps.pkl`` for a checkpoint ``<prefix>_<N>_steps.zip``, else
        ``replay_buffer.pkl`` beside ``model.zip``; ``None`` if there is none."""
        path = Path(model_path)
        if _CHECKPOINT_RE.match(path.stem):  # a checkpoint's own buffer only: the final one is of a later time
            return cls.checkpoint_sibling(path, "replay_buffer")
        candidate = path.with_name(cls.REPLAY_BUFFER)
        return candidate if path.name == cls.MODEL and candidate.is_file() else None

    @classmethod
    def pickle_free_twin(cls, model_path: str | Path) -> Path | None:
        """The ``mlp-v1`` folder saved with an SB3 ``model.zip`` / ``best_model.zip``, if there is one."""
        path = Path(model_path)
        if path.name in (cls.MODEL, cls.BEST_MODEL) and cls(path.parent).is_policy():
            return path.parent
        return None
