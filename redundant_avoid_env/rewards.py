"""The reward terms, in one table: each row generates a weight of :class:`RewardWeights`, an env argument (a field
of :class:`~.config.EnvConfig`, an entry of :data:`REWARD_ARGUMENTS`) and a row of the env's argument table.

The formulas are compiled (``kernels.reward_terms``; its test twin in ``tests/oracle``). The rows are in the order
of the kernels' weight array and output rows (``kernels.REWARD_TERMS``; a test holds them equal). Adding a term:
its formula in the kernel and in the oracle, and one row here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

__all__ = ["REWARD_ARGUMENTS", "REWARD_TABLE", "RewardTerm", "RewardWeights", "check_weight", "reward_argument_rows",
           "reward_arguments", "reward_formula"]


@dataclass(frozen=True)
class RewardTerm:
    """One reward term: its name (``RewardWeights`` field, ``info["reward_<term>"]``), the env argument that sets
    its weight, the default weight, the sign it enters the reward with, and what it measures."""

    term: str
    argument: str
    default: float
    sign: int  # +1 a bonus, -1 a penalty (the kernel's formula carries it; here for the docs)
    measures: str  # the factor the weight multiplies, as the docs write it
    meaning: str  # the env argument's row in the docs


REWARD_TABLE: tuple[RewardTerm, ...] = (
    RewardTerm("progress", "progress_weight", 1.0, +1, "Δ(goal distance)",
               "reward per unit of goal-distance progress"),
    RewardTerm("success", "success_reward", 10.0, +1, "[reached]", "bonus when the goal is reached"),
    RewardTerm("collision", "collision_penalty", 2.0, -1, "[in collision]", "penalty per step in collision"),
    RewardTerm("action", "action_penalty", 0.01, -1, "mean(a²)", "weight of ``mean(a²)``"),
    RewardTerm("smoothness", "smoothness_penalty", 0.05, -1, "mean(Δc²)", "weight of ``mean(Δc²)``"),
    RewardTerm("proximity", "proximity_penalty", 0.0, -1, "Σ_links max(0, 1 − d_link / m)",
               "weight of the near-miss cost ``Σ_links max(0, 1 − d_link / m)``, m = ``proximity_margin``, >= 0"),
)
#: The reward arguments (env argument -> :class:`RewardWeights` field).
REWARD_ARGUMENTS: dict[str, str] = {row.argument: row.term for row in REWARD_TABLE}


def check_weight(label: str, value: object) -> None:
    """``ValueError`` naming ``label`` unless ``value`` is a finite number >= 0."""
    if not (isinstance(value, (int, float, np.floating, np.integer)) and np.isfinite(value) and value >= 0):
        raise ValueError(f"{label} must be a finite number >= 0, got {value!r}")


def _check_weights(self: Any) -> None:
    for row in REWARD_TABLE:
        check_weight(f"reward weight {row.term!r}", getattr(self, row.term))


def _as_array(self: Any) -> NDArray[np.float64]:
    """The weights in the kernels' order (the table's)."""
    return np.array([getattr(self, row.term) for row in REWARD_TABLE], dtype=np.float64)


#: Weights ``w`` of the reward terms (each reported in ``info`` as ``reward_<term>``), one field per row of
#: :data:`REWARD_TABLE`.
RewardWeights = dataclasses.make_dataclass(
    "RewardWeights", [(row.term, float, dataclasses.field(default=row.default)) for row in REWARD_TABLE],
    frozen=True, namespace={"__post_init__": _check_weights, "as_array": _as_array,
                            "__doc__": "Weights ``w`` of the reward terms (:data:`REWARD_TABLE`), each reported "
                                       "in ``info`` as ``reward_<term>``."})
RewardWeights.__module__ = __name__

_T = TypeVar("_T")


def reward_arguments(after: str):  # type: ignore[no-untyped-def]
    """Class decorator (before ``@dataclass``): a ``float`` field per row of :data:`REWARD_TABLE`, named by its
    argument, with its default, inserted after the annotated field ``after``."""

    def insert(cls: type[_T]) -> type[_T]:
        annotations = dict(cls.__dict__.get("__annotations__", {}))
        if after not in annotations:
            raise ValueError(f"reward_arguments: {cls.__name__} has no field {after!r}")
        ordered: dict[str, Any] = {}
        for name, annotation in annotations.items():
            ordered[name] = annotation
            if name == after:
                for row in REWARD_TABLE:
                    ordered[row.argument] = "float"
        for row in REWARD_TABLE:
            setattr(cls, row.argument, row.default)
        cls.__annotations__ = ordered
        return cls

    return insert


def reward_formula() -> str:
    """The reward as the docs write it: ``progress · Δ(goal distance) + success · [reached] − …``."""
    parts = []
    for i, row in enumerate(REWARD_TABLE):
        sign = ("" if i == 0 else "+ ") if row.sign > 0 else ("−" if i == 0 else "− ")
        parts.append(f"{sign}{row.term} · {row.measures}")
    return " ".join(parts)


def reward_argument_rows(indent: str = "    ") -> str:
    """The env docstring's argument-table rows of the reward weights."""
    return "\n".join(f"{indent}| ``{row.argument}`` | {row.meaning} | {row.default!r} |" for row in REWARD_TABLE)
