"""ATE / RPE / drift definitions (DESIGN.md §4.4–4.6) on hand-derived cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.scoring.errors import MetricError
from app.scoring.evaluation import evaluate_trajectory
from app.scoring.metrics import Stats, _closest_after, accumulated_distances, drift, rpe_pairs
from app.scoring.options import EvaluationOptions
from app.scoring.trajectory import Trajectory
from tests.scoring.trajgen import estimate_of, ground_truth

NS = 1_000_000_000


def straight_line(n: int, step_m: float, rate_hz: float = 4.0) -> Trajectory:
    """Along +x at step_m per frame (exact binary steps such as 0.25), heading +x, level."""
    t_ns = (np.arange(n) * round(NS / rate_hz)).astype(np.int64)
    p = np.zeros((n, 3))
    p[:, 0] = np.arange(n) * step_m
    return Trajectory.create(t_ns, p, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))


def test_stats_golden_values() -> None:
    s = Stats.of(np.array([3.0, 4.0]))
    assert s == Stats(rmse=math.sqrt(12.5), mean=3.5, median=3.5, std=0.5, min=3.0, max=4.0, n=2)
    assert Stats.of(np.array([1.0, 2.0, 6.0])).median == 2.0
    assert Stats.of(np.array([1.0, 2.0, 6.0])).std == pytest.approx(
        math.sqrt(14 / 3), rel=1e-15
    )  # population
    with pytest.raises(MetricError):
        Stats.of(np.zeros(0))


@pytest.mark.parametrize("align", ["none", "se3", "sim3", "posyaw", "origin"])
def test_identical_trajectories_have_zero_error(align: str) -> None:
    gt = ground_truth(600, seed=1)
    result = evaluate_trajectory(gt, gt, EvaluationOptions(align=align))
    assert result.matched == 600 and result.coverage == 1.0
    for stats in (result.ate_trans, result.ate_rot_deg, result.rpe.trans, result.rpe.rot_deg):
        assert stats.max == pytest.approx(0.0, abs=1e-9)
    assert result.drift.t_err_pct == pytest.approx(0.0, abs=1e-9)
    assert result.drift.r_err_deg_per_m == pytest.approx(0.0, abs=1e-9)
    assert result.length_est_m == pytest.approx(result.length_ref_m, rel=1e-12)


def test_pure_one_percent_scale_error_gives_one_percent_drift() -> None:
    # Straight line, 0.25 m per frame. A segment of length L ends at the first pose strictly beyond
    # start + L, i.e. L + 0.25 m later; the estimate, 1.01 x the reference, is then off by
    # 0.01 (L + 0.25) m, so t_err = 1 % (L + 0.25) / L per segment (KITTI divides by L).
    gt = straight_line(2000, 0.25)
    est = Trajectory.create(gt.t_ns, gt.positions * 1.01, gt.quat_xyzw)
    lengths = (10.0, 20.0, 50.0, 100.0, 200.0)
    result = evaluate_trajectory(gt, est, EvaluationOptions(align="none", drift_lengths_m=lengths))
    for entry in result.drift.per_length:
        assert entry.t_err_pct == pytest.approx(1.0 * (entry.length_m + 0.25) / entry.length_m, rel=1e-9)
        assert entry.r_err_deg_per_m == 0.0
        # starts every 10 frames (2.5 m) while start + L + 0.25 m is still on the 499.75 m path
        assert entry.segments == math.floor((499.75 - 0.25 - entry.length_m) / 2.5) + 1
    # sim3 removes a pure scale error completely (on a path that is not a line)
    curved = ground_truth(1500, seed=8)
    est = Trajectory.create(curved.t_ns, curved.positions * 1.01, curved.quat_xyzw)
    scaled = evaluate_trajectory(curved, est, EvaluationOptions(align="sim3", drift_lengths_m=lengths))
    assert scaled.drift.t_err_pct == pytest.approx(0.0, abs=1e-9)
    assert scaled.alignment.scale == pytest.approx(1 / 1.01, rel=1e-12)


def test_constant_yaw_rate_error_gives_the_expected_rotation_drift() -> None:
    # Same positions, heading error growing at 0.5 deg/s; 1 m/s (0.25 m at 4 Hz). Over a segment
    # ending L + 0.25 m (= L + 0.25 s) later the relative rotation error is 0.5 (L + 0.25) deg.
    gt = straight_line(1200, 0.25, rate_hz=4.0)  # 300 s: the heading error stays below 180 deg
    rate_deg_s = 0.5
    yaw = np.radians(rate_deg_s) * (gt.t_ns / NS)
    est = Trajectory.create(gt.t_ns, gt.positions, Rotation.from_euler("z", yaw[:, None]).as_quat())
    result = evaluate_trajectory(gt, est, EvaluationOptions(align="none", drift_lengths_m=(10.0, 50.0)))
    for entry in result.drift.per_length:
        expected = rate_deg_s * (entry.length_m + 0.25) / entry.length_m
        assert entry.r_err_deg_per_m == pytest.approx(expected, rel=1e-9)
    # RPE over 2 s (8 frames at 4 Hz): exactly 1 deg of relative rotation per pair
    assert result.rpe.rot_deg.min == pytest.approx(1.0, rel=1e-9)
    assert result.rpe.rot_deg.max == pytest.approx(1.0, rel=1e-9)
    assert result.ate_rot_deg.max == pytest.approx(rate_deg_s * (gt.t_ns[-1] / NS), rel=1e-9)


def test_drift_segments_start_every_ten_frames_and_end_strictly_beyond_l() -> None:
    gt = straight_line(50, 1.0)
    p, q = gt.positions.T, gt.quat_xyzw.T  # the metrics take component-major (3, N) / (4, N)
    result = drift((10.0,), p, q, p, q)
    assert result.segment_start.tolist() == [0, 10, 20, 30]  # 40 + 10 m is beyond the path end
    assert result.per_length[0].segments == 4


def test_drift_without_any_segment_reports_none() -> None:
    gt = straight_line(30, 0.25)  # 7.25 m long
    result = evaluate_trajectory(gt, gt, EvaluationOptions(align="none", rpe_delta=1, rpe_unit="f"))
    assert result.drift.t_err_pct is None and result.drift.r_err_deg_per_m is None
    assert all(entry.segments == 0 and entry.t_err_pct is None for entry in result.drift.per_length)
    assert result.to_dict()["drift"]["t_err_pct"] is None  # type: ignore[index]


def test_ate_translation_and_rotation_golden() -> None:
    gt = straight_line(10, 1.0)
    p = np.array(gt.positions)
    p[:, 1] += 0.3  # 30 cm sideways everywhere
    q = Rotation.from_euler("z", np.full((10, 1), 2.0), degrees=True).as_quat()
    est = Trajectory.create(gt.t_ns, p, q)
    result = evaluate_trajectory(gt, est, EvaluationOptions(align="none", rpe_delta=1, rpe_unit="f"))
    assert result.ate_trans.rmse == pytest.approx(0.3, rel=1e-12)
    assert result.ate_trans.std == pytest.approx(0.0, abs=1e-12)
    assert result.ate_rot_deg.mean == pytest.approx(2.0, rel=1e-12)
    # a constant offset in the world frame changes relative motion only through the rotation
    assert result.rpe.rot_deg.max == pytest.approx(0.0, abs=1e-12)


# --- RPE pairing rules -----------------------------------------------------------------------

TIMES_S = [0.0, 0.9, 2.0, 2.15, 4.1]


def _times() -> np.ndarray:
    return np.round(np.array(TIMES_S) * NS).astype(np.int64)


def test_rpe_frame_pairs() -> None:
    t, p = np.arange(5, dtype=np.int64), np.zeros((3, 5))
    assert [x.tolist() for x in rpe_pairs(t, p, 2, "f", "all")] == [[0, 1, 2], [2, 3, 4]]
    assert [x.tolist() for x in rpe_pairs(t, p, 2, "f", "consecutive")] == [[0, 2], [2, 4]]


def test_rpe_time_pairs_all_take_the_closest_within_ten_percent() -> None:
    # i=0: 2.0 s (j=2); i=1: closest 1.25 s, rejected; i=2: 2.1 s (j=4); i=3: 1.95 s (j=4)
    i, j = rpe_pairs(_times(), np.zeros((3, 5)), 2.0, "s", "all")
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == [(0, 2), (2, 4), (3, 4)]


def test_rpe_time_pairs_consecutive_chain() -> None:
    i, j = rpe_pairs(_times(), np.zeros((3, 5)), 2.0, "s", "consecutive")
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == [(0, 2), (2, 4)]


def test_rpe_metre_pairs_follow_path_length() -> None:
    p = np.zeros((3, 5))
    p[0] = TIMES_S  # path distances equal the times above
    i, j = rpe_pairs(np.arange(5, dtype=np.int64), p, 2.0, "m", "all")
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == [(0, 2), (2, 4), (3, 4)]
    i, j = rpe_pairs(np.arange(5, dtype=np.int64), p, 2.0, "m", "consecutive")
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == [(0, 2), (2, 4)]


@pytest.mark.parametrize("seed", range(20))
def test_closest_after_equals_evo_bruteforce_with_stationary_runs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    steps = rng.exponential(0.3, 300) * (rng.random(300) > 0.3)  # many zero steps (robot stopped)
    d = np.concatenate(([0.0], np.cumsum(steps)))
    delta = float(rng.uniform(0.2, 3.0))
    got = _closest_after(d, delta)
    for i in range(d.size - 1):
        from_here = d[i + 1 :] - d[i]
        assert got[i] == i + 1 + int(np.argmin(np.abs(from_here - delta))), i


def test_no_rpe_pair_is_a_metric_error() -> None:
    gt = straight_line(5, 0.25)
    with pytest.raises(MetricError, match="no pose pair 10 s apart") as info:
        evaluate_trajectory(gt, gt, EvaluationOptions(align="none", rpe_delta=10.0))
    assert str(info.value).endswith("they span only 1 s; choose a smaller --rpe-delta")


@pytest.mark.parametrize(("delta", "unit"), [(1e-6, "s"), (1e-6, "m"), (0.1, "s"), (0.2, "m")])
def test_rpe_delta_below_the_pose_spacing_says_choose_a_larger_delta(delta: float, unit: str) -> None:
    gt = straight_line(5, 0.25)  # poses 0.25 s and 0.25 m apart
    options = EvaluationOptions(align="none", rpe_delta=delta, rpe_unit=unit)  # type: ignore[arg-type]
    with pytest.raises(MetricError) as info:
        evaluate_trajectory(gt, gt, options)
    message = str(info.value)
    assert f"no pose pair {delta:g} {unit} apart" in message
    assert message.endswith(
        "Δ is shorter than the spacing of the poses (no separation within 10% of Δ); "
        "choose a larger --rpe-delta"
    )


def test_rpe_delta_beyond_the_frames_says_choose_a_smaller_delta() -> None:
    gt = straight_line(5, 0.25)
    with pytest.raises(MetricError) as info:
        evaluate_trajectory(gt, gt, EvaluationOptions(align="none", rpe_delta=7, rpe_unit="f"))  # type: ignore[arg-type]
    assert str(info.value).endswith("they span only 4 f; choose a smaller --rpe-delta")


@pytest.mark.parametrize(
    ("delta", "unit", "problem"),
    [
        (1e30, "s", "must be in"),
        (1e30, "m", "must be in"),
        (1e30, "f", "must be in"),
        (float("nan"), "s", "must be in"),
        (0.0, "m", "must be in"),
        (1.5, "f", "whole number of frames"),
        (1e-12, "s", "below 1 ns"),
        (4e-10, "s", "below 1 ns"),  # rounds to 0 ns
    ],
)
def test_unrepresentable_rpe_delta_is_a_metric_error_not_an_overflow(
    delta: float, unit: str, problem: str
) -> None:
    t = np.arange(50, dtype=np.int64) * 100_000_000
    p = np.zeros((3, 50))
    p[0] = np.arange(50) * 0.1
    for pairs in ("all", "consecutive"):
        with pytest.raises(MetricError, match=problem):
            rpe_pairs(t, p, delta, unit, pairs)


def test_accumulated_distances() -> None:
    p = np.array([[0.0, 0, 0], [3, 4, 0], [3, 4, 0], [3, 4, 2]]).T
    assert accumulated_distances(p).tolist() == [0.0, 5.0, 5.0, 7.0]


def test_lengths_and_coverage_over_matched_poses() -> None:
    gt = ground_truth(500, seed=2)
    est = estimate_of(
        gt, seed=3, drop_every=4, noise_m=0.0, noise_rad=0.0, displacement=((0, 0, 0), (0, 0, 0))
    )
    result = evaluate_trajectory(gt, est, EvaluationOptions(align="none"))
    assert result.matched == len(est) == 375
    assert result.coverage == 375 / 500
    matched_gt = gt.positions[np.isin(gt.t_ns, gt.t_ns[np.arange(500) % 4 != 0])]
    assert result.length_ref_m == pytest.approx(float(accumulated_distances(matched_gt.T)[-1]), rel=1e-12)
    assert result.length_est_m == pytest.approx(result.length_ref_m, rel=1e-12)
