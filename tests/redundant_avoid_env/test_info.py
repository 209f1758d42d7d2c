"""The packed info (``redundant_avoid_env.info``): :func:`batch_info` over blocks is Gymnasium's own
``VectorEnv._add_info`` applied sub-env by sub-env, for any layout (keys in several blocks, rows that are not
evenly spaced, keys that a later part reports again or alone, 3-D blocks, masks all False, all True or None);
:func:`single_info` gives the single env's types, owning its values; the env's layouts name the env's keys."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import VectorEnv
from helpers_info import assert_same_info

import redundant_avoid_env  # noqa: F401  (registers the ids)
from redundant_avoid_env.info import (
    EPISODE_INFO,
    RESET_INFO,
    RESET_INFO_KEYS,
    InfoLayout,
    PackedInfo,
    batch_info,
    single_info,
)
from redundant_avoid_env.task import TASK_INFO

N = 7


def reference_single(arrays: PackedInfo, i: int) -> dict[str, Any]:
    """Sub-env ``i``'s info by the documented types, key by key (no plan, no blocks)."""
    info: dict[str, Any] = {}
    for key in arrays:
        value = arrays[key]
        if value.ndim > 1:
            info[key] = value[i].copy()
        elif value.dtype == np.bool_:
            info[key] = np.array(value[i])
        else:
            info[key] = value.dtype.type(value[i])
    return info


def reference_batch(parts: list[tuple[PackedInfo, np.ndarray | None]]) -> dict[str, Any]:
    """Gymnasium's ``_add_info``, part after part, sub-env after sub-env (what ``SyncVectorEnv`` does)."""
    vector = SimpleNamespace(num_envs=N)
    infos: dict[str, Any] = {}
    for arrays, mask in parts:
        for i in range(N):
            if mask is None or mask[i]:
                infos = VectorEnv._add_info(vector, infos, reference_single(arrays, i), i)
    return infos


def random_blocks(rng: np.random.Generator) -> list[np.ndarray]:
    """A float, an int, a bool and a 3-D float block (the task's kinds), infinities included."""
    floats = rng.normal(size=(6, N))
    floats[2, 3] = np.inf
    return [floats, rng.integers(-5, 5, size=(4, N)), rng.random((5, N)) < 0.5, rng.normal(size=(3, N, 2))]


# Part 1: keys from every block, rows unevenly spaced; part 2 reports some of them again (rows 0 and 2 of block 0,
# evenly spaced: one copy; row 3 of block 1 alone) and a key of its own; part 3 reports one key again.
FIRST = InfoLayout([("a", 0, 0), ("b", 1, 3), ("c", 0, 2), ("flag", 2, 1), ("other_flag", 2, 4), ("vec", 3, 2),
                    ("d", 0, 5), ("e", 1, 0)])
SECOND = InfoLayout([("a", 0, 1), ("c", 0, 3), ("b", 1, 2), ("new", 1, 0), ("vec", 3, 0)])
THIRD = InfoLayout([("flag", 0, 4)])  # (over a bool block alone)


def masks(rng: np.random.Generator) -> list[np.ndarray | None]:
    some = rng.random(N) < 0.5
    some[0], some[1] = True, False
    return [None, np.ones(N, bool), np.zeros(N, bool), some, ~some]


@pytest.mark.parametrize("seed", range(4))
def test_batch_info_is_gymnasiums_add_info(seed: int) -> None:
    rng = np.random.default_rng(seed)
    layouts = (FIRST, SECOND, THIRD)
    for first in masks(rng):
        for second in masks(rng):
            for third in (None, np.zeros(N, bool), rng.random(N) < 0.3):
                parts = [(PackedInfo(layout, random_blocks(rng)[:layout.n_blocks] if layout is not THIRD
                                     else random_blocks(rng)[2:3]), mask)
                         for layout, mask in zip(layouts, (first, second, third), strict=True)]
                expected = reference_batch(parts)
                before = [[block.copy() for block in packed.blocks] for packed, _ in parts]
                ours = batch_info(parts, N)
                assert_same_info(ours, expected, f"masks {first}, {second}, {third}")
                # The same content as plain dicts (a key per block) gives the same info.
                assert_same_info(batch_info([(dict(packed), mask) for packed, mask in parts], N), expected, "dicts")
                for (packed, _), copies in zip(parts, before, strict=True):  # the caller's blocks untouched
                    for block, copy in zip(packed.blocks, copies, strict=True):
                        np.testing.assert_array_equal(block, copy)
                    # (also where a key's zeros, or a later part's values, were written into a copy)


def test_batch_info_of_one_complete_part_keeps_the_key_order_and_the_callers_arrays() -> None:
    rng = np.random.default_rng(0)
    packed = PackedInfo(FIRST, random_blocks(rng))
    for mask in (None, np.ones(N, bool)):
        ours = batch_info([(packed, mask), (PackedInfo(SECOND, random_blocks(rng)), np.zeros(N, bool))], N)
        assert list(ours) == [name for key in FIRST.keys for name in (key, "_" + key)]
        assert all(np.shares_memory(ours[key], packed[key]) for key in FIRST.keys)
        masks_ = [ours["_" + key] for key in FIRST.keys]
        assert all(m.all() for m in masks_) and not np.shares_memory(masks_[0], masks_[1])
    assert batch_info([(packed, np.zeros(N, bool))], N) == {}


def test_single_info_types_and_ownership() -> None:
    rng = np.random.default_rng(1)
    packed = PackedInfo(FIRST, random_blocks(rng))
    for row in (0, 4):
        info = single_info(packed, row)
        expected = reference_single(packed, row)
        assert list(info) == list(expected)
        for key, value in expected.items():
            assert type(info[key]) is type(value) and info[key].dtype == value.dtype, key
            np.testing.assert_array_equal(info[key], value, err_msg=key)
        assert info["flag"].shape == () and isinstance(info["a"], np.float64) and isinstance(info["b"], np.int64)
        info["flag"][...] = not info["flag"]  # written into: the blocks and the other flag stay as they were
        info["vec"][:] = 99.0
        assert info["other_flag"] == expected["other_flag"] and packed["flag"][row] == expected["flag"]
        assert not np.any(packed.blocks[3] == 99.0)
    assert single_info({"x": np.arange(3.0), "y": np.array([True, False, True])}, 1) == {"x": 1.0, "y": False}


def test_layouts_name_the_envs_keys() -> None:
    assert RESET_INFO.keys == RESET_INFO_KEYS
    env = gym.make("RedundantAvoid-v0")
    _, reset = env.reset(seed=0)
    *_, step = env.step(env.action_space.sample())
    assert list(reset) == list(RESET_INFO_KEYS)
    assert list(step) == list(TASK_INFO.keys + EPISODE_INFO.keys)
    with pytest.raises(ValueError, match="each key once"):
        InfoLayout([("a", 0, 0), ("a", 1, 0)])
    with pytest.raises(ValueError, match="blocks must hold"):
        PackedInfo(FIRST, [np.zeros((6, N))])
