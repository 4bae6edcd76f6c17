"""Trajectory figures render on the Agg canvas without touching matplotlib's global backend."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from app.plots.trajectory import (
    MAX_PLOT_POINTS,
    _decimate,
    drift_figure,
    plot_evaluation,
    render_drift_png,
    render_evaluation_png,
    trajectory_figure,
)
from app.scoring.evaluation import evaluate_trajectory
from tests.scoring.trajgen import estimate_of, ground_truth

PNG = b"\x89PNG\r\n\x1a\n"


def test_render_png_and_write_svg(tmp_path: Path) -> None:
    gt = ground_truth(400, seed=1)
    evaluation = evaluate_trajectory(gt, estimate_of(gt, seed=2))
    assert render_evaluation_png(evaluation, "seq")[:8] == PNG
    plot_evaluation(evaluation, tmp_path / "f.svg", title="seq")
    assert b"<svg" in (tmp_path / "f.svg").read_bytes()[:500]


def test_figure_has_top_down_and_error_panels() -> None:
    xy = np.stack([np.arange(10.0), np.zeros(10)], axis=1)
    fig = trajectory_figure(xy, xy + 0.1, np.arange(10.0), np.full(10, 0.1), title="t")
    top, err = fig.axes
    assert top.get_xlabel() == "x (m)" and err.get_xlabel() == "distance along reference (m)"
    assert len(top.lines) == 3 and len(err.lines) == 1


def test_rendering_never_imports_pyplot_or_sets_a_backend() -> None:
    # pyplot selects a process-wide backend; a fresh interpreter shows the figures do not need it
    code = (
        "import sys, numpy as np\n"
        "from app.plots.trajectory import trajectory_figure, figure_bytes\n"
        "xy = np.zeros((3, 2)); d = np.arange(3.0)\n"
        "assert figure_bytes(trajectory_figure(xy, xy, d, d))[:4] == b'\\x89PNG'\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_long_series_are_decimated_for_drawing_only() -> None:
    keep = _decimate(10 * MAX_PLOT_POINTS)
    assert keep.size == MAX_PLOT_POINTS and keep[0] == 0 and keep[-1] == 10 * MAX_PLOT_POINTS - 1
    assert _decimate(5).tolist() == [0, 1, 2, 3, 4]


def test_drift_figure_from_stored_json(tmp_path: Path) -> None:
    gt = ground_truth(900, seed=3)
    drift = evaluate_trajectory(gt, estimate_of(gt, seed=4)).to_dict()["drift"]
    fig = drift_figure(drift, title="seq")  # type: ignore[arg-type]
    t_ax, r_ax = fig.axes
    assert r_ax.get_xlabel() == "segment length (m)"
    assert [tick.get_text() for tick in t_ax.get_xticklabels()] == ["10", "20", "50", "100", "200"]
    heights = [bar.get_height() for bar in t_ax.patches]
    expected = [e["t_err_pct"] for e in drift["per_length"]]  # type: ignore[index]
    assert heights[: len([v for v in expected if v is not None])] == [v for v in expected if v is not None]
    two = [dict(drift, label="a"), dict(drift, label="b")]  # type: ignore[call-overload]
    assert render_drift_png(two)[:8] == PNG
