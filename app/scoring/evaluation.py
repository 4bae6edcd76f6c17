"""One trajectory evaluation end to end: associate, align, ATE, RPE, drift, lengths (DESIGN.md §4).

`evaluate_trajectory(ref, est, options)` returns an immutable `TrajectoryEvaluation`; its `to_dict()`
is exactly the `drivebench evaluate --json` object of DESIGN.md §9. It also keeps the per-pose and
per-segment series that plots and cross-sequence pooling need. `pool_evaluations` aggregates several
sequences the way the leaderboard does (drift pooled over all segments of all sequences, as the KITTI
devkit does; ATE as mean / median of the per-sequence RMSE).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from app.scoring import SCORER_VERSION
from app.scoring.alignment import AlignmentResult, fit_alignment
from app.scoring.association import associate, seconds_to_ns
from app.scoring.errors import ScoringError
from app.scoring.metrics import (
    DriftResult,
    RpeResult,
    Stats,
    accumulated_distances,
    ate_errors,
    drift,
    drift_from_segments,
    path_length_m,
    rpe,
    rpe_pairs,
    separation_span,
)
from app.scoring.options import Alignment, EvaluationOptions, PairsFrom
from app.scoring.trajectory import Trajectory
from app.scoring.types import FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class PoseSeries:
    """Per matched pose (M,): reference time (ns), reference and aligned estimate positions (M, 3)
    (transposed views of the scorer's (3, M) arrays),
    ATE translation (m) and rotation (deg), reference path distance from the first match (m)."""

    t_ns: IntArray
    ref_positions: FloatArray
    est_positions: FloatArray
    ate_trans_m: FloatArray
    ate_rot_deg: FloatArray
    distance_m: FloatArray

    def __post_init__(self) -> None:
        # results are immutable values: read-only flags on the arrays (views stay views)
        for array in (
            self.t_ns,
            self.ref_positions,
            self.est_positions,
            self.ate_trans_m,
            self.ate_rot_deg,
            self.distance_m,
        ):
            array.setflags(write=False)


@dataclass(frozen=True, eq=False)
class TrajectoryEvaluation:
    """All numbers of one (reference, estimate) evaluation, with the series behind them."""

    scorer_version: str
    options: EvaluationOptions
    n_ref: int
    n_est: int
    matched: int
    coverage: float
    alignment: AlignmentResult
    ate_trans: Stats
    ate_rot_deg: Stats
    rpe: RpeResult
    drift: DriftResult
    length_ref_m: float
    length_est_m: float
    series: PoseSeries

    def to_dict(self) -> dict[str, object]:
        """The §9 `drivebench evaluate --json` object (drift errors are null without segments)."""
        return {
            "scorer_version": self.scorer_version,
            "matched": self.matched,
            "coverage": self.coverage,
            "alignment": self.alignment.to_dict(),
            "ate": {"trans": self.ate_trans.to_dict(), "rot_deg": self.ate_rot_deg.to_dict()},
            "rpe": self.rpe.to_dict(),
            "drift": self.drift.to_dict(),
            "length": {"ref_m": self.length_ref_m, "est_m": self.length_est_m},
        }


def evaluate_trajectory(
    ref: Trajectory, est: Trajectory, options: EvaluationOptions = EvaluationOptions()
) -> TrajectoryEvaluation:
    """Score `est` against the reference `ref`. Raises a `ScoringError` subclass when undefined
    (no match: AssociationError; degenerate alignment: AlignmentError; no RPE pair: MetricError)."""
    if len(ref) == 0 or len(est) == 0:
        raise ScoringError("empty trajectory: nothing to evaluate")
    for name, traj in (("reference", ref), ("estimate", est)):
        if len(traj) > 1 and not bool(np.all(np.diff(traj.t_ns) > 0)):
            raise ScoringError(f"{name} timestamps are not strictly increasing")
    match = associate(
        ref.t_ns,
        est.t_ns,
        options.association,
        seconds_to_ns(options.max_diff_s),
        seconds_to_ns(options.offset_s),
    )
    ri, ei = match.ref_index, match.est_index
    # Component-major (3, M) / (4, M) arrays from here on (see app.scoring.metrics).
    ref_p = np.take(ref.positions.T, ri, axis=1)
    ref_q = np.take(ref.quat_xyzw.T, ri, axis=1)
    est_p_raw = np.take(est.positions.T, ei, axis=1)
    est_q_raw = np.take(est.quat_xyzw.T, ei, axis=1)
    ref_t, est_t = ref.t_ns[ri], est.t_ns[ei]

    # all matched orientations: posyaw checks with them that both worlds are gravity-aligned
    alignment = fit_alignment(options.align, ref_p.T, est_p_raw.T, ref_q.T, est_q_raw.T)
    est_p, est_q = alignment.apply_cm(est_p_raw, est_q_raw)
    del est_p_raw, est_q_raw

    ate_t, ate_r = ate_errors(ref_p, ref_q, est_p, est_q)

    pairs_t, pairs_p = (ref_t, ref_p) if options.rpe_pairs_from is PairsFrom.REF else (est_t, est_p)
    i, j = rpe_pairs(pairs_t, pairs_p, options.rpe_delta, options.rpe_unit, options.rpe_pairs)
    rpe_result = rpe(
        i,
        j,
        ref_p,
        ref_q,
        est_p,
        est_q,
        delta=options.rpe_delta,
        unit=options.rpe_unit,
        pairs=options.rpe_pairs,
        span=separation_span(pairs_t, pairs_p, options.rpe_unit) if i.size == 0 else None,
    )
    distance = accumulated_distances(ref_p)
    drift_result = drift(options.drift_lengths_m, ref_p, ref_q, est_p, est_q, distance)

    return TrajectoryEvaluation(
        scorer_version=SCORER_VERSION,
        options=options,
        n_ref=len(ref),
        n_est=len(est),
        matched=len(match),
        coverage=len(match) / len(ref),
        alignment=alignment,
        ate_trans=Stats.of(ate_t, "matched poses"),
        ate_rot_deg=Stats.of(ate_r, "matched poses"),
        rpe=rpe_result,
        drift=drift_result,
        length_ref_m=float(distance[-1]),
        length_est_m=path_length_m(est_p),
        series=PoseSeries(ref_t, ref_p.T, est_p.T, ate_t, ate_r, distance),
    )


def pool_evaluations(evals: Sequence[TrajectoryEvaluation]) -> dict[str, object]:
    """Aggregate over sequences (the `aggregate` object of `drivebench evaluate-dir --json`).

    - `drift`: segments of all sequences pooled, then averaged (KITTI devkit), per length and overall.
    - `ate`: mean and median of the per-sequence translation RMSE, and stats over all matched poses.
    - `rpe`: stats over all pairs of all sequences.
    - `length`, `matched`, `coverage`: sums, and total matched / total reference poses.
    """
    if not evals:
        return {"sequences": 0}
    lengths = evals[0].drift.lengths_m
    seg_len = np.concatenate([e.drift.segment_length_m for e in evals])
    t_err = np.concatenate([e.drift.segment_t_err for e in evals])
    r_err = np.concatenate([e.drift.segment_r_err for e in evals])
    pooled_drift = drift_from_segments(lengths, seg_len, t_err, r_err)
    rmse = np.array([e.ate_trans.rmse for e in evals])
    n_ref = sum(e.n_ref for e in evals)
    matched = sum(e.matched for e in evals)
    return {
        "sequences": len(evals),
        "matched": matched,
        "coverage": matched / n_ref if n_ref else 0.0,
        "ate": {
            "rmse_mean": float(rmse.mean()),
            "rmse_median": float(np.median(rmse)),
            "trans": Stats.of(np.concatenate([e.series.ate_trans_m for e in evals])).to_dict(),
            "rot_deg": Stats.of(np.concatenate([e.series.ate_rot_deg for e in evals])).to_dict(),
        },
        "rpe": {
            "delta": evals[0].rpe.delta,
            "unit": evals[0].rpe.unit.value,
            "trans": Stats.of(np.concatenate([e.rpe.trans_errors for e in evals])).to_dict(),
            "rot_deg": Stats.of(np.concatenate([e.rpe.rot_errors_deg for e in evals])).to_dict(),
        },
        "drift": pooled_drift.to_dict(),
        "length": {
            "ref_m": float(sum(e.length_ref_m for e in evals)),
            "est_m": float(sum(e.length_est_m for e in evals)),
        },
    }


__all__ = [
    "Alignment",
    "EvaluationOptions",
    "PoseSeries",
    "TrajectoryEvaluation",
    "evaluate_trajectory",
    "pool_evaluations",
]
