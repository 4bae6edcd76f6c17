"""The CLI's trajectory figures (`drivebench evaluate --plot`): the top-down view of the aligned
estimate over the reference beside the translation error along the path, and drift per segment
length. Drawn with the same axes code as the stored figures (`app.plots.figures`); the CLI's
reference is the user's own, so nothing here is subject to the ground-truth policy."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from app.plots.figures import decimate, new_figure, plot_drift, plot_error, plot_overlay, png_bytes
from app.scoring.types import FloatArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from app.scoring.evaluation import TrajectoryEvaluation


MAX_PLOT_POINTS = 20_000
"""Long sequences are decimated evenly for drawing (the numbers are never decimated)."""


def _decimate(n: int) -> NDArray[np.intp]:
    return decimate(n, MAX_PLOT_POINTS)


def trajectory_figure(
    ref_xy: FloatArray,
    est_xy: FloatArray,
    distance_m: FloatArray,
    error_m: FloatArray,
    *,
    title: str = "",
    subtitle: str = "",
) -> Figure:
    """Two panels: (left) reference and aligned estimate in x-y, metres; (right) per-pose
    translation error (m) against the distance travelled along the reference (m).

    Inputs: (N, 2) or (N, 3) positions (only x, y drawn), (N,) distances and errors.
    Uses matplotlib's object API with the Agg canvas, so no global backend is touched.
    """
    fig = new_figure((11.0, 4.8), layout="constrained")
    top, err = fig.subplots(1, 2, width_ratios=(1.0, 1.25))
    plot_overlay(top, ref_xy, est_xy, MAX_PLOT_POINTS)
    plot_error(err, distance_m, error_m, MAX_PLOT_POINTS, subtitle)
    if title:
        fig.suptitle(title)
    return fig


def figure_bytes(fig: Figure, fmt: str = "png") -> bytes:
    return png_bytes(fig, fmt)


def evaluation_figure(evaluation: TrajectoryEvaluation, title: str = "") -> Figure:
    s = evaluation.series
    subtitle = f"rmse {evaluation.ate_trans.rmse:.3f} m, {evaluation.alignment.method.value}"
    return trajectory_figure(
        s.ref_positions, s.est_positions, s.distance_m, s.ate_trans_m, title=title, subtitle=subtitle
    )


def render_evaluation_png(evaluation: TrajectoryEvaluation, title: str = "") -> bytes:
    """PNG bytes of `evaluation_figure`."""
    return figure_bytes(evaluation_figure(evaluation, title))


def drift_figure(drift: Mapping[str, Any] | Sequence[Mapping[str, Any]], *, title: str = "") -> Figure:
    """Bars of t_err (%) and r_err (deg/m) per segment length, from the `drift` object of the
    `drivebench evaluate --json` output (or of a pooled aggregate), or from a list of such objects
    (one bar group per entry, e.g. several methods or sequences; labels from an optional "label").
    Lengths without a segment are left empty."""
    entries = [drift] if isinstance(drift, Mapping) else list(drift)
    lengths = sorted({float(e["length_m"]) for d in entries for e in d["per_length"]})

    def values(d: Mapping[str, Any], key: str) -> FloatArray:
        by_length = {float(e["length_m"]): e for e in d["per_length"]}
        cells = [by_length.get(length, {}).get(key) for length in lengths]
        return np.array([np.nan if v is None else float(v) for v in cells], dtype=np.float64)

    fig = new_figure((9.0, 3.6), layout="constrained")
    t_ax, r_ax = fig.subplots(1, 2)
    series = [
        (str(d.get("label", "")) or None, values(d, "t_err_pct"), values(d, "r_err_deg_per_m"))
        for d in entries
    ]
    plot_drift(t_ax, r_ax, lengths, series)
    if title:
        fig.suptitle(title)
    return fig


def render_drift_png(drift: Mapping[str, Any] | Sequence[Mapping[str, Any]], title: str = "") -> bytes:
    """PNG bytes of `drift_figure`."""
    return figure_bytes(drift_figure(drift, title=title))


def plot_evaluation(evaluation: TrajectoryEvaluation, path: str | Path, title: str = "") -> None:
    """Write the figure; the format follows the file suffix (png, pdf, svg; png when none)."""
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or "png"
    if fmt not in {"png", "pdf", "svg"}:
        from app.core.errors import UserError

        raise UserError(f"{target}: plot format {fmt!r} not supported (use .png, .pdf or .svg)")
    target.write_bytes(figure_bytes(evaluation_figure(evaluation, title), fmt))
