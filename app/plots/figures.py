"""The figures stored with each session result (DESIGN.md §7), drawn from `app.plots.inputs` values.

Matplotlib's object API on an Agg canvas (no pyplot, no global backend; matplotlib is imported by
the first drawing call, not at import). Lines are decimated to `WEB_MAX_POINTS` for drawing only,
so that a PNG stays small however long the session (the numbers are never decimated).

Each `draw_*` function takes one input value and returns a `Figure`; `draw_session` draws every
figure the session's inputs allow, each on its own, so that one failing figure costs only itself.
The ground-truth policy is in the types: `draw_trajectory` and `draw_localizations` need a
`TrajectoryOverlay` / `LocalizationMap`, which `app.plots.inputs` builds only for public sessions.
"""

from __future__ import annotations

import io
import logging
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from app.plots.inputs import (
    ErrorSeries,
    FigureName,
    LocalizationHistogram,
    LocalizationMap,
    PlaceRecPlots,
    SessionPlots,
    TrajectoryOverlay,
    TrajectoryPlots,
)
from app.scoring.types import FloatArray

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

log = logging.getLogger(__name__)

WEB_MAX_POINTS = 4_000
"""Points per drawn line of a stored figure: far more than its 640 px width can show."""
WEB_SIZE_IN = (6.4, 4.2)
WEB_DPI = 100
"""Stored figures are 640 x 420 px."""

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def decimate(n: int, max_points: int) -> NDArray[np.intp]:
    """Indices of at most `max_points` evenly spread samples of `n`, first and last included."""
    if n <= max_points:
        return np.arange(n, dtype=np.intp)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(np.intp))


def new_figure(
    size_in: tuple[float, float] = WEB_SIZE_IN,
    dpi: int = WEB_DPI,
    layout: Literal["constrained"] | None = None,
) -> Figure:
    """An empty figure on its own Agg canvas (no pyplot state). The stored figures use fixed
    margins (`_margins`): a layout engine measures every label again and doubles the drawing time."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size_in, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def _margins(fig: Figure, title: str, *, right: float = 0.97, wspace: float = 0.2) -> None:
    """Fixed margins for labels in the default font, and the session name on top when given."""
    if title:
        fig.suptitle(title, fontsize="medium", y=0.985)
    fig.subplots_adjust(left=0.12, right=right, bottom=0.12, top=0.86 if title else 0.9, wspace=wspace)


def png_bytes(fig: Figure, fmt: str = "png") -> bytes:
    """The figure encoded as `fmt` (png, pdf, svg)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt)
    return buffer.getvalue()


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's IHDR chunk."""
    if data[:8] != PNG_SIGNATURE or data[12:16] != b"IHDR":
        raise ValueError("not a PNG")
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


# ---- axes: shared with the CLI's figures (app.plots.trajectory) ----------------------------------


def plot_overlay(
    ax: Axes, ref_xy: FloatArray, est_xy: FloatArray, max_points: int, alignment: str = ""
) -> None:
    """Reference and aligned estimate, top-down, equal axes (m)."""
    keep = decimate(ref_xy.shape[0], max_points)
    ax.plot(ref_xy[keep, 0], ref_xy[keep, 1], color="0.25", lw=1.4, label="reference")
    label = f"estimate (aligned, {alignment})" if alignment else "estimate (aligned)"
    ax.plot(est_xy[keep, 0], est_xy[keep, 1], color="tab:red", lw=1.0, label=label)
    if keep.size:
        ax.plot(ref_xy[0, 0], ref_xy[0, 1], "o", color="0.25", ms=5, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("top-down view")
    ax.grid(True, lw=0.3)
    ax.legend(loc="best", fontsize="small")


def plot_error(
    ax: Axes, distance_m: FloatArray, error_m: FloatArray, max_points: int, subtitle: str = ""
) -> None:
    """Translation error (m) against the distance travelled along the reference (m)."""
    keep = decimate(distance_m.shape[0], max_points)
    ax.plot(distance_m[keep], error_m[keep], color="tab:blue", lw=0.9)
    ax.set_xlabel("distance along reference (m)")
    ax.set_ylabel("translation error (m)")
    ax.set_title("ATE along the path" + (f"  ({subtitle})" if subtitle else ""))
    ax.set_ylim(bottom=0.0)
    ax.grid(True, lw=0.3)


def plot_drift(
    t_ax: Axes,
    r_ax: Axes,
    lengths_m: Sequence[float],
    series: Sequence[tuple[str | None, FloatArray, FloatArray]],
) -> None:
    """Bars of t_err (%) and r_err (deg/m) per segment length, one bar group per (label, t, r)
    entry; NaN (no segment of that length) leaves the bar empty."""
    width = 0.8 / max(len(series), 1)
    x = np.arange(len(lengths_m), dtype=float)
    for k, (label, t, r) in enumerate(series):
        offset = (k - (len(series) - 1) / 2) * width
        t_ax.bar(x + offset, t, width, label=label)
        r_ax.bar(x + offset, r, width, label=label)
    for ax, ylabel in ((t_ax, "translation drift t_err (%)"), (r_ax, "rotation drift r_err (deg/m)")):
        ax.set_xticks(x, [f"{length:g}" for length in lengths_m])
        ax.set_xlabel("segment length (m)")
        ax.set_ylabel(ylabel)
        ax.grid(True, axis="y", lw=0.3)
    if len(series) > 1 and any(label for label, _, _ in series):
        t_ax.legend(fontsize="small")


# ---- the stored figures --------------------------------------------------------------------------


def draw_trajectory(overlay: TrajectoryOverlay, title: str = "") -> Figure:
    """Top-down reference path and aligned estimate (reveals the ground truth: public sessions)."""
    fig = new_figure((6.4, 5.2))
    plot_overlay(fig.subplots(), overlay.ref_xy, overlay.est_xy, WEB_MAX_POINTS, overlay.alignment)
    _margins(fig, title)
    return fig


def draw_error(errors: ErrorSeries, title: str = "") -> Figure:
    """Translation error against distance travelled."""
    fig = new_figure()
    plot_error(
        fig.subplots(), errors.distance_m, errors.error_m, WEB_MAX_POINTS, f"RMSE {errors.rmse_m:.3f} m"
    )
    _margins(fig, title)
    return fig


def draw_drift(errors: ErrorSeries, title: str = "") -> Figure:
    """KITTI drift per segment length (mean t_err and r_err of the segments of each length)."""
    fig = new_figure()
    t_ax, r_ax = fig.subplots(1, 2)
    plot_drift(t_ax, r_ax, errors.lengths_m.tolist(), [(None, errors.t_err_pct, errors.r_err_deg_per_m)])
    _margins(fig, title, wspace=0.4)
    return fig


def draw_localizations(located: LocalizationMap, title: str = "") -> Figure:
    """The paper's Fig. 4 (left): localizations on the map, coloured by weight (reveals positions:
    public sessions). Outliers (weight ≥ 1) are always drawn, on top."""
    fig = new_figure((6.4, 5.2))
    ax = fig.subplots()
    n = located.loc_xy.shape[0]
    outlier = located.weights >= 1.0
    keep = np.union1d(decimate(n, WEB_MAX_POINTS), np.flatnonzero(outlier))
    keep = keep[np.argsort(located.weights[keep], kind="stable")]  # outliers last, on top
    vmax = max(1.0, float(located.weights.max())) if n else 1.0
    points = ax.scatter(
        located.loc_xy[keep, 0],
        located.loc_xy[keep, 1],
        c=located.weights[keep],
        cmap="viridis",
        vmin=0.0,
        vmax=vmax,
        s=9,
        linewidths=0,
    )
    fig.colorbar(points, ax=ax, label="weight (< 1: true positive)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x in the map (m)")
    ax.set_ylabel("y in the map (m)")
    ax.set_title(f"{n} localizations, {int(outlier.sum())} with weight ≥ 1")
    ax.grid(True, lw=0.3)
    _margins(fig, title, right=1.0)
    return fig


def draw_histogram(histogram: LocalizationHistogram, title: str = "") -> Figure:
    """The paper's Fig. 4 (right): true-positive localizations per distance bin (eq. 6)."""
    fig = new_figure()
    ax = fig.subplots()
    edges, counts = histogram.bin_edges_m, histogram.bin_counts
    if counts.size:
        # One filled step polygon, however many bins (a bar per bin costs a patch each, and a
        # `stairs` patch computes its limits segment by segment: 0.3 s for 4000 bins).
        heights = np.append(counts, counts[-1]).astype(np.float64)
        ax.fill_between(edges, heights, step="post", color="tab:blue", alpha=0.85, linewidth=0)
        width = float(edges[1] - edges[0])
        ax.set_xlim(float(edges[0]), float(edges[-1]))
    else:
        width = float("nan")
    s_prf = "undefined" if histogram.s_prf is None else f"{histogram.s_prf:.3f}"
    ax.set_title(f"s_PRF {s_prf}, N_tp {histogram.n_tp:g}, N_fp {histogram.n_fp:g}")
    ax.set_xlabel("distance travelled (m)")
    ax.set_ylabel(f"true positives per {width:g} m" if counts.size else "true positives")
    ax.grid(True, axis="y", lw=0.3)
    _margins(fig, title)
    return fig


# ---- one session's figures -----------------------------------------------------------------------


@dataclass(frozen=True)
class RenderedFigure:
    """A stored figure: its name, PNG bytes and size in pixels."""

    name: FigureName
    png: bytes
    width_px: int
    height_px: int


def _planned(plots: SessionPlots) -> list[tuple[FigureName, Callable[[], Figure]]]:
    if isinstance(plots, TrajectoryPlots):
        plan: list[tuple[FigureName, Callable[[], Figure]]] = []
        overlay = plots.overlay
        if overlay is not None:
            plan.append((FigureName.TRAJECTORY, lambda: draw_trajectory(overlay, plots.title)))
        plan.append((FigureName.ERROR, lambda: draw_error(plots.errors, plots.title)))
        plan.append((FigureName.DRIFT, lambda: draw_drift(plots.errors, plots.title)))
        return plan
    assert isinstance(plots, PlaceRecPlots)
    plan = []
    located = plots.map
    if located is not None:
        plan.append((FigureName.LOCALIZATIONS, lambda: draw_localizations(located, plots.title)))
    plan.append((FigureName.HISTOGRAM, lambda: draw_histogram(plots.histogram, plots.title)))
    return plan


def draw_session(plots: SessionPlots) -> list[RenderedFigure]:
    """Every figure the inputs allow, as PNG; a figure that fails to draw is logged and left out."""
    out = []
    for name, draw in _planned(plots):
        try:
            data = png_bytes(draw())
            width, height = png_size(data)
        except Exception:  # a figure is never worth a scoring result
            log.exception("figure %s of %s could not be drawn; stored without it", name, plots.title)
            continue
        out.append(RenderedFigure(name, data, width, height))
    return out


def figure_alt(name: FigureName | str, session: str) -> str:
    """Alternative text of a stored figure (pages)."""
    what: dict[str, str] = {
        FigureName.TRAJECTORY: "Top-down view of the reference path and the aligned estimate",
        FigureName.ERROR: "Translation error against distance travelled",
        FigureName.DRIFT: "Translation and rotation drift per segment length",
        FigureName.LOCALIZATIONS: "Localizations on the map, coloured by weight",
        FigureName.HISTOGRAM: "Histogram of true-positive localizations over distance travelled",
    }
    return f"{what.get(str(name), str(name))}, session {session}"


__all__ = [
    "PNG_SIGNATURE",
    "WEB_MAX_POINTS",
    "RenderedFigure",
    "decimate",
    "draw_drift",
    "draw_error",
    "draw_histogram",
    "draw_localizations",
    "draw_session",
    "draw_trajectory",
    "figure_alt",
    "new_figure",
    "plot_drift",
    "plot_error",
    "plot_overlay",
    "png_bytes",
    "png_size",
]
