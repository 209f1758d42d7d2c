"""Labelled states as named NumPy arrays: the one save / load / concatenate of the distillation pipelines' data.

A subclass is a dataclass whose fields are all arrays of the same length (``T`` rows):
:class:`agents.training.route_choice.ChoiceData` and :class:`agents.training.route_distillation.RouteData`.
Files are ``.npz`` of plain arrays plus a JSON ``meta`` string, written atomically and read with
``allow_pickle=False`` (label files may come from elsewhere: nothing in them is unpickled).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, ClassVar, Self

import numpy as np

__all__ = ["LabelledArrays"]


class LabelledArrays:
    """Base of a dataclass of equal-length arrays: ``len``, :meth:`save`, :meth:`concatenate`, :meth:`load`."""

    #: What the data is called in the loader's refusal ("route-choice data").
    KIND: ClassVar[str] = "labelled data"

    @classmethod
    def array_names(cls) -> tuple[str, ...]:
        """The field names, in order (the ``.npz`` keys besides ``meta``)."""
        return tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]

    def __len__(self) -> int:
        return int(getattr(self, self.array_names()[0]).shape[0])

    def save(self, path: str | Path, meta: dict[str, Any]) -> Path:
        """Write the arrays and ``meta`` (as JSON) to ``path``; atomic (a temporary file, then a rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, **{name: getattr(self, name) for name in self.array_names()},
                            meta=np.array(json.dumps(meta, default=str)))
        tmp.replace(path)
        return path

    @classmethod
    def concatenate(cls, parts: list[Self]) -> Self:
        """The rows of ``parts``, one after another."""
        return cls(**{name: np.concatenate([getattr(p, name) for p in parts]) for name in cls.array_names()})

    @classmethod
    def load(cls, paths: list[str | Path]) -> Self:
        """The concatenation of ``.npz`` files :meth:`save` wrote (``ValueError`` for none, or a file of other
        data)."""
        parts = []
        for path in paths:
            with np.load(Path(path), allow_pickle=False) as data:
                missing = [name for name in cls.array_names() if name not in data.files]
                if missing:
                    raise ValueError(f"{path}: not {cls.KIND} (missing {missing})")
                parts.append(cls(**{name: data[name] for name in cls.array_names()}))
        if not parts:
            raise ValueError("no data files given")
        return cls.concatenate(parts)
