"""The labelled-data base: save / load round trip for both pipelines' data, and the refusals."""

from __future__ import annotations

import numpy as np
import pytest

from agents.training.route_choice import ChoiceData, load_choice_data
from agents.training.route_distillation import RouteData, load_route_data


def _choice(rows: int, offset: float = 0.0) -> ChoiceData:
    rng = np.random.default_rng(rows)
    return ChoiceData(observations=rng.random((rows, 5), dtype=np.float32) + offset,
                      values=rng.random((rows, 3), dtype=np.float32), q=rng.random((rows, 6)),
                      goal=rng.random((rows, 2)), centers=rng.random((rows, 1, 2)), velocities=rng.random((rows, 1, 2)),
                      radii=rng.random((rows, 1)), elapsed=np.arange(rows), expert_acted=np.ones(rows, bool))


def _route(rows: int) -> RouteData:
    rng = np.random.default_rng(rows)
    return RouteData(rng.random((rows, 5), dtype=np.float32), rng.random((rows, 6), dtype=np.float32),
                     np.ones(rows, bool), np.zeros(rows, bool), np.ones(2, bool), np.zeros(2, bool))


def test_round_trip_and_concatenation(tmp_path) -> None:
    a, b = _choice(4), _choice(3, 1.0)
    a.save(tmp_path / "a.npz", {"seed": 1})
    b.save(tmp_path / "b.npz", {"seed": 2})
    loaded = load_choice_data([tmp_path / "a.npz", tmp_path / "b.npz"])
    assert len(loaded) == 7 and ChoiceData.array_names()[0] == "observations"
    for name in ChoiceData.array_names():
        np.testing.assert_array_equal(getattr(loaded, name), np.concatenate([getattr(a, name), getattr(b, name)]))
    assert not list(tmp_path.glob("*.tmp.npz"))  # written atomically: no temporary file left
    route = _route(5)
    route.save(tmp_path / "r.npz", {})
    again = load_route_data([tmp_path / "r.npz"])
    np.testing.assert_array_equal(again.labels, route.labels)


def test_refusals(tmp_path) -> None:
    _route(3).save(tmp_path / "r.npz", {})
    with pytest.raises(ValueError, match="not route-choice data"):
        load_choice_data([tmp_path / "r.npz"])
    _choice(3).save(tmp_path / "c.npz", {})
    with pytest.raises(ValueError, match="not route-distillation data"):
        load_route_data([tmp_path / "c.npz"])
    with pytest.raises(ValueError, match="no data files"):
        load_choice_data([])
    np.savez(tmp_path / "o.npz", **{name: np.array([{"x": 1}], dtype=object) for name in ChoiceData.array_names()})
    with pytest.raises(ValueError, match="pickle"):  # object arrays would need unpickling: refused by numpy
        load_choice_data([tmp_path / "o.npz"])
