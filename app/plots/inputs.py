"""What a figure is drawn from, split by what it may reveal (DESIGN.md §7, ground-truth policy).

Two families of inputs, as separate types, so that the policy is a matter of which value exists:

- **Error-only** (any session): `ErrorSeries` (translation error against distance travelled and
  drift per segment length) and `LocalizationHistogram` (true positives per distance bin). They hold
  scalars along the path and nothing else: no position, no aligned estimate, no transform.
- **Ground-truth-revealing** (public sessions only): `TrajectoryOverlay` (the reference path with
  the aligned estimate) and `LocalizationMap` (the localizations in the map frame, by weight).

`trajectory_plots` / `placerec_plots` take a scorer result and `shows_groundtruth` and build the
revealing value only when it is true; for a hidden session the positions are dropped here, before
any drawing code sees them. `app.plots.figures` draws from these values alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from app.scoring.types import FloatArray, IntArray

if TYPE_CHECKING:
    from app.scoring.evaluation import TrajectoryEvaluation
    from app.scoring.placerec import PlaceRecResult


class FigureName(StrEnum):
    """The stored figures of one session result (their names are part of the API)."""

    TRAJECTORY = "trajectory"  # top-down reference and aligned estimate: reveals the ground truth
    ERROR = "error"  # translation error against distance travelled
    DRIFT = "drift"  # KITTI drift per segment length
    LOCALIZATIONS = "localizations"  # paper Fig. 4 left: localizations on the map by weight: reveals
    HISTOGRAM = "histogram"  # paper Fig. 4 right: true positives per distance bin


GROUNDTRUTH_FIGURES = frozenset({FigureName.TRAJECTORY, FigureName.LOCALIZATIONS})
"""Figures that show a ground-truth path or positions from which it can be read."""

TRAJECTORY_FIGURES = (FigureName.TRAJECTORY, FigureName.ERROR, FigureName.DRIFT)
PLACEREC_FIGURES = (FigureName.LOCALIZATIONS, FigureName.HISTOGRAM)


def allowed_figures(names: tuple[FigureName, ...], shows_groundtruth: bool) -> tuple[FigureName, ...]:
    """The figures of `names` a session may have: all when its ground truth is public, else the
    error-only ones."""
    return tuple(n for n in names if shows_groundtruth or n not in GROUNDTRUTH_FIGURES)


def _frozen(*arrays: NDArray[np.generic]) -> None:
    for array in arrays:
        array.setflags(write=False)


@dataclass(frozen=True, eq=False)
class ErrorSeries:
    """Error-only series of one trajectory evaluation (safe for a hidden session).

    - `distance_m`       (M,) distance travelled along the reference from the first match (m)
    - `error_m`          (M,) translation error of each matched pose after alignment (m)
    - `lengths_m`        (K,) the drift segment lengths (m)
    - `t_err_pct`        (K,) mean translation drift per length (%), NaN where no segment
    - `r_err_deg_per_m`  (K,) mean rotation drift per length (deg/m), NaN where no segment
    - `rmse_m`           the ATE RMSE (m), for the caption
    """

    distance_m: FloatArray
    error_m: FloatArray
    lengths_m: FloatArray
    t_err_pct: FloatArray
    r_err_deg_per_m: FloatArray
    rmse_m: float

    def __post_init__(self) -> None:
        for name in ("distance_m", "error_m", "lengths_m", "t_err_pct", "r_err_deg_per_m"):
            if getattr(self, name).ndim != 1:
                raise ValueError(f"ErrorSeries.{name} must be one-dimensional")
        if self.distance_m.shape != self.error_m.shape:
            raise ValueError("ErrorSeries: distance_m and error_m differ in length")
        if not self.lengths_m.shape == self.t_err_pct.shape == self.r_err_deg_per_m.shape:
            raise ValueError("ErrorSeries: the drift arrays differ in length")
        _frozen(self.distance_m, self.error_m, self.lengths_m, self.t_err_pct, self.r_err_deg_per_m)

    @classmethod
    def from_evaluation(cls, evaluation: TrajectoryEvaluation) -> ErrorSeries:
        """Copies of the scalar series only: every position array of the evaluation is left behind."""

        def per_length(value: float | None) -> float:
            return np.nan if value is None else float(value)

        per = evaluation.drift.per_length
        return cls(
            distance_m=np.array(evaluation.series.distance_m, dtype=np.float64),
            error_m=np.array(evaluation.series.ate_trans_m, dtype=np.float64),
            lengths_m=np.array([p.length_m for p in per], dtype=np.float64),
            t_err_pct=np.array([per_length(p.t_err_pct) for p in per], dtype=np.float64),
            r_err_deg_per_m=np.array([per_length(p.r_err_deg_per_m) for p in per], dtype=np.float64),
            rmse_m=float(evaluation.ate_trans.rmse),
        )


@dataclass(frozen=True, eq=False)
class TrajectoryOverlay:
    """Ground-truth-revealing: the reference path and the aligned estimate, (M, 2) x-y in the
    reference frame (m). Built only for a session whose ground truth is public."""

    ref_xy: FloatArray
    est_xy: FloatArray
    alignment: str

    def __post_init__(self) -> None:
        if self.ref_xy.ndim != 2 or self.ref_xy.shape[1] != 2 or self.ref_xy.shape != self.est_xy.shape:
            raise ValueError("TrajectoryOverlay: ref_xy and est_xy must both be (M, 2)")
        _frozen(self.ref_xy, self.est_xy)

    @classmethod
    def from_evaluation(cls, evaluation: TrajectoryEvaluation) -> TrajectoryOverlay:
        s = evaluation.series
        return cls(
            ref_xy=np.array(s.ref_positions[:, :2], dtype=np.float64),
            est_xy=np.array(s.est_positions[:, :2], dtype=np.float64),
            alignment=evaluation.alignment.method.value,
        )


@dataclass(frozen=True, eq=False)
class LocalizationHistogram:
    """Error-only: the s_PRF histogram of eq. 6 (safe for a hidden session).

    - `bin_edges_m`  (m + 1,) edges iΔ along the reference path (m)
    - `bin_counts`   (m,) true-positive localizations per bin
    - `s_prf`        the regularity score (None when undefined), `n_tp`, `n_fp` for the caption
    """

    bin_edges_m: FloatArray
    bin_counts: IntArray
    s_prf: float | None
    n_tp: float
    n_fp: float

    def __post_init__(self) -> None:
        if self.bin_edges_m.ndim != 1 or self.bin_counts.shape != (max(self.bin_edges_m.shape[0] - 1, 0),):
            raise ValueError("LocalizationHistogram: bin_counts must have one entry per bin of bin_edges_m")
        _frozen(self.bin_edges_m, self.bin_counts)

    @classmethod
    def from_result(cls, result: PlaceRecResult) -> LocalizationHistogram:
        return cls(
            bin_edges_m=np.array(result.figure.bin_edges_m, dtype=np.float64),
            bin_counts=np.array(result.figure.bin_counts, dtype=np.int64),
            s_prf=result.s_prf,
            n_tp=float(result.n_tp),
            n_fp=float(result.n_fp),
        )


@dataclass(frozen=True, eq=False)
class LocalizationMap:
    """Ground-truth-revealing: the localizations (N, 2) x-y in the map frame G (m) with their
    weights (N,) (0: true positive; ≥ 1: outlier). Built only for a public session."""

    loc_xy: FloatArray
    weights: FloatArray

    def __post_init__(self) -> None:
        if self.loc_xy.ndim != 2 or self.loc_xy.shape[1] != 2 or self.weights.shape != self.loc_xy.shape[:1]:
            raise ValueError("LocalizationMap: loc_xy must be (N, 2) and weights (N,)")
        _frozen(self.loc_xy, self.weights)

    @classmethod
    def from_result(cls, result: PlaceRecResult) -> LocalizationMap:
        return cls(
            loc_xy=np.array(result.figure.loc_xy_map, dtype=np.float64),
            weights=np.array(result.weights, dtype=np.float64),
        )


@dataclass(frozen=True)
class TrajectoryPlots:
    """The drawing inputs of one odometry/mapping session; `overlay` is None for a hidden session."""

    title: str
    errors: ErrorSeries
    overlay: TrajectoryOverlay | None = None


@dataclass(frozen=True)
class PlaceRecPlots:
    """The drawing inputs of one place-recognition session; `map` is None for a hidden session."""

    title: str
    histogram: LocalizationHistogram
    map: LocalizationMap | None = None


SessionPlots = TrajectoryPlots | PlaceRecPlots


def trajectory_plots(
    evaluation: TrajectoryEvaluation, *, title: str, shows_groundtruth: bool
) -> TrajectoryPlots:
    """The inputs the policy allows for this session (positions only when `shows_groundtruth`)."""
    overlay = TrajectoryOverlay.from_evaluation(evaluation) if shows_groundtruth else None
    return TrajectoryPlots(title=title, errors=ErrorSeries.from_evaluation(evaluation), overlay=overlay)


def placerec_plots(result: PlaceRecResult, *, title: str, shows_groundtruth: bool) -> PlaceRecPlots:
    """The inputs the policy allows for this session (map positions only when `shows_groundtruth`)."""
    located = LocalizationMap.from_result(result) if shows_groundtruth else None
    return PlaceRecPlots(title=title, histogram=LocalizationHistogram.from_result(result), map=located)
