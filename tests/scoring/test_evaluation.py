"""evaluate_trajectory's JSON object (DESIGN.md §9) and pooling over sequences."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.scoring import SCORER_VERSION
from app.scoring.errors import AssociationError, ScoringError
from app.scoring.evaluation import evaluate_trajectory, pool_evaluations
from app.scoring.options import EvaluationOptions
from tests.scoring.trajgen import estimate_of, ground_truth

STATS_KEYS = {"rmse", "mean", "median", "std", "min", "max", "n"}


def test_to_dict_is_exactly_the_design_schema() -> None:
    gt = ground_truth(800, seed=1)
    d = evaluate_trajectory(gt, estimate_of(gt, seed=2)).to_dict()
    assert set(d) == {"scorer_version", "matched", "coverage", "alignment", "ate", "rpe", "drift", "length"}
    assert d["scorer_version"] == SCORER_VERSION
    # §9's four keys, plus (added, never renamed) the median tilt between the body z axes
    assert set(d["alignment"]) == {"method", "scale", "rotation", "translation", "z_tilt_median_deg"}  # type: ignore[arg-type]
    assert 0.0 < d["alignment"]["z_tilt_median_deg"] < 30.0  # type: ignore[index]
    assert np.array(d["alignment"]["rotation"]).shape == (3, 3)  # type: ignore[index]
    assert len(d["alignment"]["translation"]) == 3  # type: ignore[index]
    assert set(d["ate"]) == {"trans", "rot_deg"}  # type: ignore[arg-type]
    assert set(d["ate"]["trans"]) == STATS_KEYS  # type: ignore[index]
    assert set(d["rpe"]) == {"delta", "unit", "trans", "rot_deg"}  # type: ignore[arg-type]
    assert d["rpe"]["unit"] == "s" and d["rpe"]["delta"] == 2.0  # type: ignore[index]
    assert set(d["drift"]) == {"lengths_m", "t_err_pct", "r_err_deg_per_m", "per_length"}  # type: ignore[arg-type]
    assert [e["length_m"] for e in d["drift"]["per_length"]] == [10.0, 20.0, 50.0, 100.0, 200.0]  # type: ignore[index]
    assert set(d["drift"]["per_length"][0]) == {"length_m", "segments", "t_err_pct", "r_err_deg_per_m"}  # type: ignore[index]
    assert set(d["length"]) == {"ref_m", "est_m"}  # type: ignore[arg-type]
    json.dumps(d, allow_nan=False)  # plain JSON types only


def test_evaluation_keeps_per_pose_series_for_plots() -> None:
    gt = ground_truth(300, seed=3)
    result = evaluate_trajectory(gt, estimate_of(gt, seed=4))
    s = result.series
    assert s.ref_positions.shape == s.est_positions.shape == (result.matched, 3)
    assert s.ate_trans_m.shape == s.distance_m.shape == (result.matched,)
    assert s.distance_m[0] == 0.0 and s.distance_m[-1] == pytest.approx(result.length_ref_m)
    assert float(np.sqrt(np.mean(s.ate_trans_m**2))) == pytest.approx(result.ate_trans.rmse, rel=1e-12)


def test_pooling_averages_all_segments_not_per_sequence_means() -> None:
    gt_long, gt_short = ground_truth(2000, seed=5), ground_truth(400, seed=6)
    a = evaluate_trajectory(gt_long, estimate_of(gt_long, seed=7, noise_m=0.02))
    b = evaluate_trajectory(gt_short, estimate_of(gt_short, seed=8, noise_m=0.2))
    pooled = pool_evaluations([a, b])
    segs = np.concatenate([a.drift.segment_t_err, b.drift.segment_t_err])
    assert pooled["drift"]["t_err_pct"] == pytest.approx(100 * segs.mean(), rel=1e-12)  # type: ignore[index]
    per_seq_mean = (a.drift.t_err_pct + b.drift.t_err_pct) / 2  # type: ignore[operator]
    assert pooled["drift"]["t_err_pct"] != pytest.approx(per_seq_mean, rel=1e-3)  # type: ignore[index]
    assert pooled["ate"]["rmse_mean"] == pytest.approx((a.ate_trans.rmse + b.ate_trans.rmse) / 2)  # type: ignore[index]
    assert pooled["matched"] == a.matched + b.matched
    assert pooled["coverage"] == (a.matched + b.matched) / 2400
    assert pooled["length"]["ref_m"] == pytest.approx(a.length_ref_m + b.length_ref_m)  # type: ignore[index]
    per_length = pooled["drift"]["per_length"]  # type: ignore[index]
    assert per_length[0]["segments"] == a.drift.per_length[0].segments + b.drift.per_length[0].segments
    assert pool_evaluations([]) == {"sequences": 0}


def test_no_overlap_in_time_is_an_association_error() -> None:
    gt = ground_truth(100, seed=9)
    late = estimate_of(gt, seed=10)
    from app.scoring.trajectory import Trajectory

    shifted = Trajectory.create(late.t_ns + 10**12, late.positions, late.quat_xyzw)
    with pytest.raises(AssociationError):
        evaluate_trajectory(gt, shifted)
    with pytest.raises(ScoringError, match="offset_s"):
        EvaluationOptions(offset_s=float("nan"))


def test_options_validate_and_accept_strings() -> None:
    o = EvaluationOptions(align="se3", rpe_unit="m", rpe_pairs="consecutive", rpe_pairs_from="est")  # type: ignore[arg-type]
    assert o.align.value == "se3" and o.to_dict()["rpe_unit"] == "m"
    for bad in (
        {"align": "affine"},
        {"max_diff_s": -1.0},
        {"rpe_delta": 0.0},
        {"rpe_unit": "f", "rpe_delta": 1.5},
        {"drift_lengths_m": ()},
        {"drift_lengths_m": (10.0, 10.0)},
        # bounds that keep int64 nanoseconds from overflowing (each was an OverflowError)
        {"offset_s": 1e30},
        {"offset_s": -1.000001e6},
        {"max_diff_s": 1e30},
        {"rpe_delta": 1e30},
        {"rpe_delta": 1e30, "rpe_unit": "f"},
        {"rpe_delta": 1e-12},  # below 1 ns: would round to Δ = 0
        {"drift_lengths_m": (10.0, 1e30)},
    ):
        with pytest.raises(ScoringError):
            EvaluationOptions(**bad)  # type: ignore[arg-type]


def test_unsorted_trajectories_built_in_code_are_rejected() -> None:
    from app.scoring.trajectory import Trajectory

    gt = ground_truth(50, seed=11)
    shuffled = Trajectory.create(gt.t_ns[::-1], gt.positions[::-1], gt.quat_xyzw[::-1])
    with pytest.raises(ScoringError, match="estimate timestamps are not strictly increasing"):
        evaluate_trajectory(gt, shuffled)


def test_bounds_are_inclusive_at_their_limits() -> None:
    o = EvaluationOptions(offset_s=-1e6, max_diff_s=1e3, rpe_delta=1e7, drift_lengths_m=(1e6,))
    assert o.offset_s == -1e6 and o.rpe_delta == 1e7
    assert EvaluationOptions(rpe_delta=1e-9).rpe_delta == 1e-9
    assert EvaluationOptions(rpe_delta=1e7, rpe_unit="f").rpe_delta == 1e7  # type: ignore[arg-type]


def test_result_arrays_are_read_only() -> None:
    gt = ground_truth(400, seed=9)
    ev = evaluate_trajectory(gt, estimate_of(gt, seed=10))
    arrays = {
        "series.t_ns": ev.series.t_ns,
        "series.ref_positions": ev.series.ref_positions,
        "series.est_positions": ev.series.est_positions,
        "series.ate_trans_m": ev.series.ate_trans_m,
        "series.ate_rot_deg": ev.series.ate_rot_deg,
        "series.distance_m": ev.series.distance_m,
        "alignment.rotation": ev.alignment.rotation,
        "alignment.translation": ev.alignment.translation,
        "rpe.i": ev.rpe.i,
        "rpe.j": ev.rpe.j,
        "rpe.trans_errors": ev.rpe.trans_errors,
        "rpe.rot_errors_deg": ev.rpe.rot_errors_deg,
        "drift.segment_length_m": ev.drift.segment_length_m,
        "drift.segment_start": ev.drift.segment_start,
        "drift.segment_t_err": ev.drift.segment_t_err,
        "drift.segment_r_err": ev.drift.segment_r_err,
    }
    for name, array in arrays.items():
        assert array.size > 0, name
        with pytest.raises(ValueError, match="read-only"):
            array[...] = 0
        assert not array.flags.writeable, name
    rmse = ev.ate_trans.rmse
    assert float(np.sqrt(np.mean(ev.series.ate_trans_m**2))) == pytest.approx(rmse, rel=1e-12)
    pooled = pool_evaluations([ev, ev])  # pooling concatenates, never writes
    assert pooled["matched"] == 2 * ev.matched
