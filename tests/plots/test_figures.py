"""The stored figures: PNG, size, decimation, and which figures a session's inputs allow."""

from __future__ import annotations

import numpy as np
import pytest

from app.plots.figures import (
    PNG_SIGNATURE,
    WEB_MAX_POINTS,
    draw_error,
    draw_histogram,
    draw_localizations,
    draw_session,
    draw_trajectory,
    png_bytes,
    png_size,
)
from app.plots.inputs import (
    ErrorSeries,
    FigureName,
    LocalizationHistogram,
    TrajectoryOverlay,
    allowed_figures,
    placerec_plots,
    trajectory_plots,
)
from app.scoring.evaluation import evaluate_trajectory
from app.scoring.placerec import evaluate_place_recognition
from app.scoring.trajectory import Trajectory
from tests.scoring.trajgen import estimate_of, ground_truth

MAX_FIGURE_BYTES = 200_000


@pytest.fixture(scope="module")
def long_evaluation():  # type: ignore[no-untyped-def]
    # 60 000 poses (100 min at 10 Hz): three times more than any line of a figure keeps.
    gt = ground_truth(60_000, seed=11)
    return evaluate_trajectory(gt, estimate_of(gt, seed=12))


def test_every_figure_of_a_long_public_session_is_a_small_png(long_evaluation) -> None:  # type: ignore[no-untyped-def]
    drawn = draw_session(trajectory_plots(long_evaluation, title="loc/long", shows_groundtruth=True))
    assert [f.name for f in drawn] == [FigureName.TRAJECTORY, FigureName.ERROR, FigureName.DRIFT]
    for figure in drawn:
        assert figure.png[:8] == PNG_SIGNATURE
        assert 0 < len(figure.png) < MAX_FIGURE_BYTES, (figure.name, len(figure.png))
        assert (figure.width_px, figure.height_px) == png_size(figure.png)
    sizes = {f.name: (f.width_px, f.height_px) for f in drawn}
    assert sizes[FigureName.ERROR] == (640, 420) and sizes[FigureName.TRAJECTORY] == (640, 520)


def test_lines_are_decimated_for_drawing_and_keep_both_ends(long_evaluation) -> None:  # type: ignore[no-untyped-def]
    plots = trajectory_plots(long_evaluation, title="t", shows_groundtruth=True)
    assert plots.overlay is not None
    n = plots.errors.distance_m.shape[0]
    assert n > 2 * WEB_MAX_POINTS  # the numbers are not decimated
    for fig in (draw_trajectory(plots.overlay), draw_error(plots.errors)):
        for line in fig.axes[0].lines:
            x = np.asarray(line.get_xdata())
            assert x.size <= WEB_MAX_POINTS
    err_line = draw_error(plots.errors).axes[0].lines[0]
    x = np.asarray(err_line.get_xdata())
    assert x[0] == plots.errors.distance_m[0] and x[-1] == plots.errors.distance_m[-1]


def test_a_hidden_session_gets_error_figures_from_positionless_inputs() -> None:
    gt = ground_truth(500, seed=3)
    evaluation = evaluate_trajectory(gt, estimate_of(gt, seed=4))
    plots = trajectory_plots(evaluation, title="t", shows_groundtruth=False)
    assert plots.overlay is None
    assert [f.name for f in draw_session(plots)] == [FigureName.ERROR, FigureName.DRIFT]
    # ErrorSeries holds one-dimensional series only (and copies: not views of the evaluation's).
    arrays = [getattr(plots.errors, k) for k in ("distance_m", "error_m", "lengths_m", "t_err_pct")]
    assert all(a.ndim == 1 for a in arrays)
    assert not np.shares_memory(plots.errors.error_m, evaluation.series.ate_trans_m)
    np.testing.assert_array_equal(plots.errors.error_m, evaluation.series.ate_trans_m)


def test_error_series_refuses_positions() -> None:
    xy = np.zeros((4, 2))
    with pytest.raises(ValueError, match="one-dimensional"):
        ErrorSeries(xy, xy, np.zeros(1), np.zeros(1), np.zeros(1), rmse_m=0.0)
    with pytest.raises(ValueError, match=r"\(M, 2\)"):
        TrajectoryOverlay(np.zeros((4, 3)), np.zeros((4, 3)), alignment="se3")


def test_allowed_figures_drop_exactly_the_ground_truth_ones() -> None:
    every = tuple(FigureName)
    assert allowed_figures(every, True) == every
    assert set(allowed_figures(every, False)) == {FigureName.ERROR, FigureName.DRIFT, FigureName.HISTOGRAM}


def _placerec_result():  # type: ignore[no-untyped-def]
    gt = ground_truth(600, seed=5)
    locs = Trajectory.create(gt.t_ns[::15], gt.positions[::15], gt.quat_xyzw[::15])
    return evaluate_place_recognition(gt, locs)


def test_place_recognition_figures_are_the_papers_fig_4_pair() -> None:
    result = _placerec_result()
    public = draw_session(placerec_plots(result, title="p", shows_groundtruth=True))
    hidden = draw_session(placerec_plots(result, title="p", shows_groundtruth=False))
    assert [f.name for f in public] == [FigureName.LOCALIZATIONS, FigureName.HISTOGRAM]
    assert [f.name for f in hidden] == [FigureName.HISTOGRAM]
    plots = placerec_plots(result, title="p", shows_groundtruth=True)
    assert plots.map is not None
    located = draw_localizations(plots.map)
    ax = located.axes[0]
    np.testing.assert_array_equal(ax.collections[0].get_array(), np.sort(result.weights))
    histogram = draw_histogram(plots.histogram)
    assert histogram.axes[0].get_xlabel() == "distance travelled (m)"
    assert int(np.asarray(result.figure.bin_counts).sum()) == int(plots.histogram.bin_counts.sum())


def test_an_empty_histogram_still_draws() -> None:
    empty = LocalizationHistogram(np.zeros(1), np.zeros(0, dtype=np.int64), s_prf=None, n_tp=0.0, n_fp=0.0)
    assert png_bytes(draw_histogram(empty))[:8] == PNG_SIGNATURE


def test_a_figure_that_fails_is_left_out_and_the_others_are_drawn(monkeypatch: pytest.MonkeyPatch) -> None:
    import app.plots.figures as figures

    gt = ground_truth(300, seed=6)
    plots = trajectory_plots(
        evaluate_trajectory(gt, estimate_of(gt, seed=7)), title="t", shows_groundtruth=True
    )

    def broken(*_: object, **__: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(figures, "draw_error", broken)
    assert [f.name for f in draw_session(plots)] == [FigureName.TRAJECTORY, FigureName.DRIFT]


def test_png_size_refuses_other_bytes() -> None:
    with pytest.raises(ValueError, match="not a PNG"):
        png_size(b"GIF89a" + bytes(30))
