"""The reward table generates the reward weights, the env arguments and their docs, in the kernels' order."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from redundant_avoid_env import kernels
from redundant_avoid_env.config import EnvConfig
from redundant_avoid_env.env import RedundantAvoidEnv
from redundant_avoid_env.rewards import REWARD_ARGUMENTS, REWARD_TABLE, RewardWeights
from redundant_avoid_env.task import RewardWeights as TaskRewardWeights


def test_the_table_is_in_the_kernels_order() -> None:
    # The kernel's weight array and its output rows are indexed in kernels.REWARD_TERMS order.
    assert tuple(row.term for row in REWARD_TABLE) == kernels.REWARD_TERMS
    assert [f.name for f in dataclasses.fields(RewardWeights)] == list(kernels.REWARD_TERMS)
    weights = RewardWeights(**{row.term: float(i + 1) for i, row in enumerate(REWARD_TABLE)})
    np.testing.assert_array_equal(weights.as_array(), np.arange(1.0, len(REWARD_TABLE) + 1))
    assert TaskRewardWeights is RewardWeights


def test_each_row_is_an_env_argument_with_its_default() -> None:
    fields = {f.name: f for f in dataclasses.fields(EnvConfig)}
    assert REWARD_ARGUMENTS == {row.argument: row.term for row in REWARD_TABLE}
    for row in REWARD_TABLE:
        assert fields[row.argument].default == row.default
        assert getattr(RewardWeights(), row.term) == row.default
    config = EnvConfig(**{row.argument: 0.5 + i for i, row in enumerate(REWARD_TABLE)})
    assert config.reward_weights == RewardWeights(**{row.term: 0.5 + i for i, row in enumerate(REWARD_TABLE)})
    assert pickle.loads(pickle.dumps(config.reward_weights)) == config.reward_weights
    # The generated fields sit where the hand-written ones did, before the observation switches.
    names = list(fields)
    assert names.index("workspace_half_width") + 1 == names.index(REWARD_TABLE[0].argument)


@pytest.mark.parametrize("row", REWARD_TABLE, ids=lambda row: row.term)
def test_each_weight_is_checked(row) -> None:
    for bad in (-1.0, float("nan"), True, "1"):
        with pytest.raises(ValueError, match=f"{row.argument} must be a finite number >= 0"):
            EnvConfig(**{row.argument: bad})
    with pytest.raises(ValueError, match=f"reward weight '{row.term}' must be a finite number >= 0"):
        RewardWeights(**{row.term: -1.0})


def test_the_env_docs_list_every_term() -> None:
    doc = RedundantAvoidEnv.__doc__ or ""
    assert "<reward" not in doc
    for row in REWARD_TABLE:
        assert f"| ``{row.argument}`` | {row.meaning} | {row.default!r} |" in doc
        assert f"{row.term} · {row.measures}" in doc
