"""Comparing a batched info dict with Gymnasium's ``SyncVectorEnv``'s, key for key."""

from __future__ import annotations

from typing import Any

import numpy as np


def assert_same_info(ours: dict[str, Any], theirs: dict[str, Any], where: str) -> None:
    """Same keys (masks included), dtypes, shapes and values; ``final_obs`` entry by entry; nested dicts alike."""
    assert set(ours) == set(theirs), f"{where}: keys {sorted(set(ours) ^ set(theirs))}"
    for key, expected in theirs.items():
        value = ours[key]
        label = f"{where}: {key}"
        if isinstance(expected, dict):
            assert_same_info(value, expected, label)
        elif expected.dtype == object:  # final_obs: the ended sub-envs' observations, None elsewhere
            assert value.dtype == object and value.shape == expected.shape, label
            for a, b in zip(value, expected, strict=True):
                assert (a is None) == (b is None), label
                if b is not None:
                    np.testing.assert_array_equal(a, b, err_msg=label)
        else:
            assert value.dtype == expected.dtype and value.shape == expected.shape, label
            np.testing.assert_array_equal(value, expected, err_msg=label)
