"""The per-decision NumPy helpers give NumPy's own results bit for bit (they only skip its wrappers)."""

from __future__ import annotations

import numpy as np
import pytest

from redundant_avoid_env.arrays import clip, norm_last


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_clip_is_np_clip_bit_for_bit(dtype: type) -> None:
    values = np.random.default_rng(0).normal(0.0, 3.0, (64, 9)).astype(dtype)
    values[0, :4] = [np.nan, -0.0, np.inf, -np.inf]
    for low, high in ((-1.0, 1.0), (-10.0, 10.0), (-0.5, 2.0)):
        ours, numpy = clip(values, low, high), np.clip(values, low, high)
        assert ours.dtype == numpy.dtype
        np.testing.assert_array_equal(ours, numpy)
        np.testing.assert_array_equal(np.signbit(ours), np.signbit(numpy))


def test_norm_last_is_np_linalg_norm_bit_for_bit() -> None:
    values = np.random.default_rng(1).normal(0.0, 7.0, (50, 5, 2))
    values[0, 0] = [np.nan, 1.0]
    np.testing.assert_array_equal(norm_last(values), np.linalg.norm(values, axis=-1))
    assert norm_last(np.zeros((3, 0))).tolist() == [0.0, 0.0, 0.0]
