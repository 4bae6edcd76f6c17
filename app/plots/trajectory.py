"""Trajectory figures (DESIGN.md §7): the top-down view of the aligned estimate over the reference
with the translation error along the reference path, and drift per segment length."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from app.scoring.types import FloatArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from app.scoring.evaluation import TrajectoryEvaluation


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


def drift_figure(drift: Mapping[str, Any] | Sequence[Mapping[str, Any]], *, title: str = "") -> Figure:
    """Bars of t_err (%) and r_err (deg/m) per segment length, from the `drift` object of the
    `drivebench evaluate --json` output (or of a pooled aggregate), or from a list of such objects
    (one bar group per entry, e.g. several methods or sequences; labels from an optional "label").
    Lengths without a segment are left empty."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    series = [drift] if isinstance(drift, Mapping) else list(drift)
    lengths = sorted({float(e["length_m"]) for d in series for e in d["per_length"]})
    fig = Figure(figsize=(9.0, 3.6), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    t_ax, r_ax = fig.subplots(1, 2)
    width = 0.8 / max(len(series), 1)
    x = np.arange(len(lengths), dtype=float)
    for k, d in enumerate(series):
        by_length = {float(e["length_m"]): e for e in d["per_length"]}
        t = [by_length.get(length, {}).get("t_err_pct") for length in lengths]
        r = [by_length.get(length, {}).get("r_err_deg_per_m") for length in lengths]
        offset = (k - (len(series) - 1) / 2) * width
        label = str(d.get("label", "")) or None
        t_ax.bar(x + offset, [np.nan if v is None else v for v in t], width, label=label)
        r_ax.bar(x + offset, [np.nan if v is None else v for v in r], width, label=label)
    for ax, ylabel in ((t_ax, "translation drift t_err (%)"), (r_ax, "rotation drift r_err (deg/m)")):
        ax.set_xticks(x, [f"{length:g}" for length in lengths])
        ax.set_xlabel("segment length (m)")
        ax.set_ylabel(ylabel)
        ax.grid(True, axis="y", lw=0.3)
    if len(series) > 1 and any("label" in d for d in series):
        t_ax.legend(fontsize="small")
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
