"""Small NumPy helpers for the per-decision paths (the policies' and the shield's), where NumPy's Python-level
wrappers cost more than the work on a batch of a few dozen rows."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["clip", "norm_last"]


def clip(values: ArrayLike, low: ArrayLike, high: ArrayLike) -> NDArray:
    """``np.clip(values, low, high)``, bit for bit for ``low < 0 < high`` (every use: ±1, ± an observation clip;
    NaN stays NaN, ``-0.0`` stays ``-0.0``; at a bound of exactly 0 a ``-0.0`` would come out ``0.0``), as two
    ufunc calls: ``np.clip``'s wrappers cost ~1 µs more per call."""
    return np.minimum(np.maximum(values, low), high)


def norm_last(values: NDArray[np.floating]) -> NDArray[np.floating]:
    """``np.linalg.norm(values, axis=-1)`` of a real array, bit for bit (NumPy's own formula for that case,
    ``sqrt(sum(x * x))``), without its argument handling."""
    return np.sqrt(np.add.reduce(values * values, axis=-1))
