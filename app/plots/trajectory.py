"""Trajectory figures: top-down view of the aligned estimate over the reference, and the
translation error along the reference path (DESIGN.md §7 "top-down trajectory vs ground truth,
error vs distance")."""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from app.scoring.evaluation import TrajectoryEvaluation

FloatArray = NDArray[np.float64]

MAX_PLOT_POINTS = 20_000
"""Long sequences are decimated evenly for drawing (the numbers are never decimated)."""


def _decimate(n: int) -> NDArray[np.intp]:
    if n <= MAX_PLOT_POINTS:
        return np.arange(n, dtype=np.intp)
    return np.unique(np.linspace(0, n - 1, MAX_PLOT_POINTS).round().astype(np.intp))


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
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    keep = _decimate(ref_xy.shape[0])
    fig = Figure(figsize=(11.0, 4.8), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    top, err = fig.subplots(1, 2, width_ratios=(1.0, 1.25))
    top.plot(ref_xy[keep, 0], ref_xy[keep, 1], color="0.25", lw=1.4, label="reference")
    top.plot(est_xy[keep, 0], est_xy[keep, 1], color="tab:red", lw=1.0, label="estimate (aligned)")
    if keep.size:
        top.plot(ref_xy[0, 0], ref_xy[0, 1], "o", color="0.25", ms=5, label="start")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title("top-down view")
    top.grid(True, lw=0.3)
    top.legend(loc="best", fontsize="small")

    err.plot(distance_m[keep], error_m[keep], color="tab:blue", lw=0.9)
    err.set_xlabel("distance along reference (m)")
    err.set_ylabel("translation error (m)")
    err.set_title("ATE along the path" + (f"  ({subtitle})" if subtitle else ""))
    err.set_ylim(bottom=0.0)
    err.grid(True, lw=0.3)
    if title:
        fig.suptitle(title)
    return fig


def figure_bytes(fig: Figure, fmt: str = "png") -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt)
    return buffer.getvalue()


def evaluation_figure(evaluation: TrajectoryEvaluation, title: str = "") -> Figure:
    s = evaluation.series
    subtitle = f"rmse {evaluation.ate_trans.rmse:.3f} m, {evaluation.alignment.method.value}"
    return trajectory_figure(
        s.ref_positions, s.est_positions, s.distance_m, s.ate_trans_m, title=title, subtitle=subtitle
    )


def render_evaluation_png(evaluation: TrajectoryEvaluation, title: str = "") -> bytes:
    """PNG bytes of `evaluation_figure` (for storing with a result)."""
    return figure_bytes(evaluation_figure(evaluation, title))


def plot_evaluation(evaluation: TrajectoryEvaluation, path: str | Path, title: str = "") -> None:
    """Write the figure; the format follows the file suffix (png, pdf, svg; png when none)."""
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or "png"
    if fmt not in {"png", "pdf", "svg"}:
        from app.core.errors import UserError

        raise UserError(f"{target}: plot format {fmt!r} not supported (use .png, .pdf or .svg)")
    target.write_bytes(figure_bytes(evaluation_figure(evaluation, title), fmt))
