"""agents.evaluation.curves: runs aligned on their common evaluation steps, IQM and bootstrap intervals (rliable)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rliable")

from agents.evaluation.curves import iqm_curves, plot_iqm_curves, read_runs  # noqa: E402


def _run(folder: Path, rows: list[tuple[int, float, float]]) -> Path:
    folder.mkdir(parents=True)
    lines = ["timesteps,success_rate,collision_rate"] + [f"{t},{s},{c}" for t, s, c in rows]
    (folder / "learning_curve.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_runs_align_and_the_iqm_is_the_middle_half(tmp_path: Path) -> None:
    values = [0.1, 0.4, 0.6, 0.9]
    runs = [_run(tmp_path / f"s{i}", [(0, 0.0, 0.5), (100, v, 0.1), (200, v, 0.1)] + ([(300, 1.0, 0.0)] if i else []))
            for i, v in enumerate(values)]
    steps, scores = read_runs(runs, "success_rate")
    assert steps.tolist() == [0, 100, 200]  # step 300: not every run has it
    points, intervals = iqm_curves({"r": scores}, reps=500)
    np.testing.assert_allclose(points["r"], [0.0, 0.5, 0.5])  # IQM of 4 runs: mean of the middle two
    assert np.all(intervals["r"][0] <= points["r"] + 1e-12) and np.all(points["r"] <= intervals["r"][1] + 1e-12)
    assert intervals["r"][1][1] > intervals["r"][0][1]  # the seeds differ: a real interval
    assert plot_iqm_curves({"r": steps}, points, intervals, tmp_path / "c.png", "success").is_file()


def test_bad_input_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="metric"):
        read_runs([tmp_path], "reward")
    with pytest.raises(ValueError, match="learning_curve.csv"):
        read_runs([tmp_path], "success_rate")
    with pytest.raises(ValueError, match="at least one"):
        read_runs([], "success_rate")


def test_the_axis_top_is_checked_and_applied(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib.axes

    steps, points = {"r": np.array([0, 100])}, {"r": np.array([0.02, 0.01])}
    intervals = {"r": np.array([[0.01, 0.0], [0.03, 0.02]])}
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="ymax"):
            plot_iqm_curves(steps, points, intervals, tmp_path / "bad.png", "collision rate", ymax=bad)
    assert not (tmp_path / "bad.png").exists()
    limits = []
    original = matplotlib.axes.Axes.set_ylim
    monkeypatch.setattr(matplotlib.axes.Axes, "set_ylim",
                        lambda self, *args, **kwargs: limits.append(args) or original(self, *args, **kwargs))
    assert plot_iqm_curves(steps, points, intervals, tmp_path / "low.png", "collision rate", ymax=0.1).is_file()
    ours = [args for args in limits if len(args) == 2]  # the function's own (bottom, top) call
    assert ours and ours[-1] == (pytest.approx(-0.002), pytest.approx(0.102))
