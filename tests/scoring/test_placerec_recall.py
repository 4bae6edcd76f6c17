"""Absolute recall: robust T_WG, query-frame assignment, thresholds, silence counting against."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.scoring.errors import PlaceRecognitionError
from app.scoring.geometry import R_C_CP, rot_z, rotation_angle_deg
from app.scoring.interpolation import interpolate_se3
from app.scoring.placerec import PlaceRecOptions, evaluate_place_recognition
from app.scoring.placerec_recall import default_query_times, select_query_frames
from app.scoring.trajectory import Trajectory

S = 1_000_000_000
T0 = 1_537_000_000 * S  # a realistic epoch: exact integer arithmetic matters there


def loop_reference(duration_s: float = 100.0, rate_hz: float = 10.0, straight: bool = False) -> Trajectory:
    """A 15 m radius loop at 1 m/s (or a straight corridor), camera poses in W."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    if straight:
        heading = np.zeros_like(t)
        xyz = np.column_stack([t, np.zeros_like(t), np.full_like(t, 0.4)])
    else:
        heading = t / 15.0 + math.pi / 2
        xyz = np.column_stack([15 * np.cos(t / 15.0), 15 * np.sin(t / 15.0), np.full_like(t, 0.4)])
    R_WC = rot_z(heading) @ R_C_CP.T
    return Trajectory.create(T0 + np.round(t * S).astype(np.int64), xyz, Rotation.from_matrix(R_WC).as_quat())


def T_GW_true() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rot_z(np.array([0.7]))[0]
    T[:3, 3] = [20.0, -35.0, 0.5]
    return T


def localize(
    ref: Trajectory, t_ns: np.ndarray, T_GW: np.ndarray, rng: np.random.Generator, pos_err: np.ndarray
) -> Trajectory:
    """Localizations T_GC at t_ns: truth mapped into G, plus position errors (n, 3) in W and
    0.2 deg rotation noise."""
    at = interpolate_se3(ref.t_ns, ref.positions, ref.quat_xyzw, t_ns)
    p_G = (at.positions + pos_err) @ T_GW[:3, :3].T + T_GW[:3, 3]
    noise = Rotation.from_rotvec(rng.normal(0, math.radians(0.2) / math.sqrt(3), (t_ns.size, 3))).as_matrix()
    R_G = T_GW[:3, :3] @ at.rotations @ noise
    return Trajectory.create(t_ns, p_G, Rotation.from_matrix(R_G).as_quat())


def mixed_case(seed: int) -> tuple[Trajectory, Trajectory, dict[str, np.ndarray]]:
    """100 query frames: 60 good, 10 off by 2 m, 10 gross (20 m, 60 deg), 20 silent."""
    rng = np.random.default_rng(seed)
    ref = loop_reference()
    queries = default_query_times(int(ref.t_ns[0]), int(ref.t_ns[-1]))
    assert queries.size == 100
    order = rng.permutation(100)
    good, medium, gross = np.sort(order[:60]), np.sort(order[60:70]), np.sort(order[70:80])
    answered = np.sort(order[:80])
    err = np.zeros((100, 3))
    err[good] = rng.normal(0, 0.02, (60, 3))
    direction = rng.uniform(0, 2 * math.pi, 10)
    err[medium, 0], err[medium, 1] = 2.0 * np.cos(direction), 2.0 * np.sin(direction)
    err[gross, :2] = 20.0 * rng.choice([-1.0, 1.0], (10, 2))
    loc = localize(ref, queries[answered], T_GW_true(), rng, err[answered])
    # gross ones also get a 60 deg heading error
    R = loc.rotations()
    is_gross = np.isin(answered, gross)
    R[is_gross] = rot_z(np.full(10, math.radians(60)))[0] @ R[is_gross]
    loc = Trajectory.create(loc.t_ns, loc.positions, Rotation.from_matrix(R).as_quat())
    return ref, loc, {"good": good, "medium": medium, "gross": gross}


@pytest.mark.parametrize("seed", range(3))
def test_recall_counts_good_medium_gross_and_silent_queries(seed: int) -> None:
    ref, loc, _ = mixed_case(seed)
    r = evaluate_place_recognition(ref, loc)
    assert r.recall is not None
    assert r.recall.queries == 100 and r.recall.answered == 80
    assert r.recall.localized == (60, 60, 70)
    assert r.recall.percent == (60.0, 60.0, 70.0)
    assert r.recall.to_dict() == {
        "thresholds": [[0.25, 2.0], [0.5, 5.0], [5.0, 10.0]],
        "percent": [60.0, 60.0, 70.0],
        "queries": 100,
    }
    # T_WG = T_GW^-1 recovered from the 60 good localizations
    assert r.recall.T_WG is not None
    E = r.recall.T_WG @ T_GW_true()
    assert np.linalg.norm(E[:3, 3]) < 0.05
    assert rotation_angle_deg(E[None, :3, :3])[0] < 0.1
    assert r.recall.inliers == 60


def test_recall_survives_a_majority_of_gross_outliers() -> None:
    # 30 good, 45 scattered gross errors: consensus, not averaging, finds T_WG.
    rng = np.random.default_rng(7)
    ref = loop_reference()
    t = default_query_times(int(ref.t_ns[0]), int(ref.t_ns[-1]))[:75]
    err = np.zeros((75, 3))
    bad = rng.permutation(75)[:45]
    err[bad, :2] = rng.uniform(-40, 40, (45, 2))
    loc = localize(ref, t, T_GW_true(), rng, err)
    R = loc.rotations()
    R[bad] = rot_z(rng.uniform(-math.pi, math.pi, 45)) @ R[bad]
    loc = Trajectory.create(loc.t_ns, loc.positions, Rotation.from_matrix(R).as_quat())
    r = evaluate_place_recognition(ref, loc)
    assert r.recall is not None and r.recall.T_WG is not None
    E = r.recall.T_WG @ T_GW_true()
    assert np.linalg.norm(E[:3, 3]) < 0.05
    assert r.recall.localized[0] == 30


def test_collinear_localizations_along_a_corridor_still_give_t_wg() -> None:
    rng = np.random.default_rng(3)
    ref = loop_reference(duration_s=40.0, straight=True)
    t = default_query_times(int(ref.t_ns[0]), int(ref.t_ns[-1]))
    loc = localize(ref, t, T_GW_true(), rng, rng.normal(0, 0.02, (t.size, 3)))
    r = evaluate_place_recognition(ref, loc)
    assert r.recall is not None and r.recall.T_WG is not None
    E = r.recall.T_WG @ T_GW_true()
    assert rotation_angle_deg(E[None, :3, :3])[0] < 0.2
    assert r.recall.percent == (100.0, 100.0, 100.0)


def test_a_query_is_answered_only_within_half_a_frame_period() -> None:
    rng = np.random.default_rng(0)
    ref = loop_reference(duration_s=20.0)
    q = default_query_times(int(ref.t_ns[0]), int(ref.t_ns[-1]))  # 20 queries
    t = q.copy()
    t[3] += 40_000_000  # 40 ms late: still this frame
    t[5] -= 60_000_000  # 60 ms early: another frame, the query stays silent
    loc = localize(ref, t, T_GW_true(), rng, np.zeros((t.size, 3)))
    r = evaluate_place_recognition(ref, loc)
    assert r.recall is not None
    assert r.recall.answered == 19 and r.recall.localized == (19, 19, 19)
    wider = evaluate_place_recognition(ref, loc, PlaceRecOptions(query_tolerance_s=0.07))
    assert wider.recall is not None and wider.recall.answered == 20


def test_given_query_times_outside_the_ground_truth_are_left_out() -> None:
    rng = np.random.default_rng(1)
    ref = loop_reference(duration_s=20.0)
    q = default_query_times(int(ref.t_ns[0]), int(ref.t_ns[-1]))
    loc = localize(ref, q[:10], T_GW_true(), rng, np.zeros((10, 3)))
    queries = np.concatenate([[int(ref.t_ns[0]) - S], q, [int(ref.t_ns[-1]) + S]]).astype(np.int64)
    r = evaluate_place_recognition(ref, loc, query_t_ns=queries)
    assert r.recall is not None and r.recall.queries == 20
    assert r.recall.percent == (50.0, 50.0, 50.0)
    with pytest.raises(PlaceRecognitionError, match="query times"):
        evaluate_place_recognition(ref, loc, query_t_ns=np.array([int(ref.t_ns[-1]) + S], dtype=np.int64))


def test_no_usable_localization_means_zero_recall_and_odometry_means_none() -> None:
    ref = loop_reference(duration_s=10.0)
    early = Trajectory.create(np.array([int(ref.t_ns[0]) - S]), np.zeros((1, 3)), np.array([[0.0, 0, 0, 1]]))
    r = evaluate_place_recognition(ref, early)
    assert r.recall is not None
    assert r.recall.percent == (0.0, 0.0, 0.0) and r.recall.queries == 10 and r.recall.T_WG is None
    odo = evaluate_place_recognition(ref, early, reference_is_ground_truth=False)
    assert odo.recall is None and odo.to_dict()["recall"] is None


def test_default_grid_and_frame_subsampling() -> None:
    grid = default_query_times(T0, T0 + 3 * S)
    assert (grid - T0).tolist() == [0, S, 2 * S, 3 * S]
    rng = np.random.default_rng(2)
    frames = T0 + np.arange(0, 100) * 100_000_000 + rng.integers(-3_000_000, 3_000_000, 100)
    frames.sort()
    picked = select_query_frames(frames)
    assert picked.size == 10
    assert np.all(np.isin(picked, frames))
    assert np.all(np.abs(np.diff(picked) - S) < 10_000_000)
    assert select_query_frames(frames[:1]).tolist() == frames[:1].tolist()


def _few(n_good: int, gross: bool = False) -> tuple[Trajectory, Trajectory]:
    """`n_good` accurate localizations at the first query frames of a 20 s loop, then optionally
    one 50 m / 90 deg off; the map frame G is T_GW_true()."""
    rng = np.random.default_rng(11)
    ref = loop_reference(duration_s=20.0)
    q = default_query_times(int(ref.t_ns[0]), int(ref.t_ns[-1]))
    n = n_good + int(gross)
    err = np.zeros((n, 3))
    if gross:
        err[-1, :2] = [30.0, 40.0]
    loc = localize(ref, q[:n], T_GW_true(), rng, err)
    if gross:
        R = loc.rotations()
        R[-1] = rot_z(np.array([math.pi / 2]))[0] @ R[-1]
        loc = Trajectory.create(loc.t_ns, loc.positions, Rotation.from_matrix(R).as_quat())
    return ref, loc


def test_a_single_localization_50_m_and_90_deg_off_does_not_grade_itself() -> None:
    ref, loc = _few(0, gross=True)
    r = evaluate_place_recognition(ref, loc)
    assert r.recall is not None and r.recall.queries == 20 and r.recall.answered == 1
    assert r.recall.localized == (0, 0, 0) and r.recall.percent == (0.0, 0.0, 0.0)
    assert r.recall.T_WG is None and r.recall.inliers == 1
    assert r.recall.reason == "only 1 localization(s) agree on it, the minimum consensus is 3"
    details = r.details()["recall"]
    assert details["T_WG"] is None and details["min_inliers"] == 3
    assert details["T_WG_reason"] == r.recall.reason
    assert list(r.to_dict()["recall"]) == ["thresholds", "percent", "queries"]  # the §9 shape


@pytest.mark.parametrize(
    ("n_good", "gross", "min_inliers", "localized"),
    [
        (3, False, 3, 3),  # exactly the minimum consensus: estimated, all three within 0.25 m, 2 deg
        (3, True, 3, 3),  # the gross one is an outlier of a 3-strong consensus and counts against
        (2, False, 3, 0),  # one short: not estimated, nothing localized
        (2, True, 3, 0),  # two agree, the third is gross: still one short
        (2, False, 2, 2),  # the constant is an option
    ],
)
def test_minimum_consensus_on_both_sides_of_the_threshold(
    n_good: int, gross: bool, min_inliers: int, localized: int
) -> None:
    ref, loc = _few(n_good, gross)
    r = evaluate_place_recognition(ref, loc, PlaceRecOptions(recall_min_inliers=min_inliers))
    assert r.recall is not None and r.recall.queries == 20
    assert r.recall.answered == n_good + int(gross) and r.recall.inliers == n_good
    assert r.recall.localized == (localized, localized, localized)
    assert r.recall.percent == pytest.approx([100.0 * localized / 20] * 3, abs=1e-12)
    assert (r.recall.T_WG is not None) == (localized > 0)
    assert (r.recall.reason is None) == (localized > 0)
    if r.recall.T_WG is not None:
        np.testing.assert_allclose(r.recall.T_WG, np.linalg.inv(T_GW_true()), atol=0.05)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_minimum_consensus_must_be_a_positive_integer(bad: object) -> None:
    with pytest.raises(PlaceRecognitionError, match="recall_min_inliers"):
        PlaceRecOptions(recall_min_inliers=bad)  # type: ignore[arg-type]


def _loop_at(t_s: np.ndarray) -> Trajectory:
    """The 15 m loop of `loop_reference` sampled at the given times (s after T0)."""
    heading = t_s / 15.0 + math.pi / 2
    xyz = np.column_stack([15 * np.cos(t_s / 15.0), 15 * np.sin(t_s / 15.0), np.full_like(t_s, 0.4)])
    R_WC = rot_z(heading) @ R_C_CP.T
    t_ns = T0 + np.round(t_s * S).astype(np.int64)
    return Trajectory.create(t_ns, xyz, Rotation.from_matrix(R_WC).as_quat())


@pytest.mark.parametrize(
    ("case", "old_grid_percent"),
    [
        # 7.5 Hz images: every other 1 Hz grid time falls between two frames, 67 ms from both
        ("7.5 Hz", 100.0 * 11 / 21),
        # 10 Hz images with three frames dropped around seconds 5 ... 9: those grid times are
        # 0.2 s from the nearest frame
        ("dropped frames", 100.0 * 15 / 20),
    ],
)
def test_default_query_frames_are_the_references_own_samples(case: str, old_grid_percent: float) -> None:
    if case == "7.5 Hz":
        t_s = np.arange(151) * (2.0 / 15.0)  # 0 ... 20 s
    else:
        k = np.arange(200)
        drop = np.isin(k, [10 * j + d for j in range(5, 10) for d in (-1, 0, 1)])
        t_s = k[~drop] * 0.1
    ref = _loop_at(t_s)
    frames = select_query_frames(ref.t_ns)
    # A perfect method localizing exactly the 1 Hz query frames of the session's images.
    loc = localize(ref, frames, T_GW_true(), np.random.default_rng(5), np.zeros((frames.size, 3)))
    r = evaluate_place_recognition(ref, loc)
    assert r.recall is not None
    assert r.recall.queries == frames.size and r.recall.answered == frames.size
    assert r.recall.percent == (100.0, 100.0, 100.0)
    # The former default, a 1 Hz grid from the first stamp, misses frames out of phase with it.
    grid = default_query_times(int(ref.t_ns[0]), int(ref.t_ns[-1]))
    old = evaluate_place_recognition(ref, loc, query_t_ns=grid)
    assert old.recall is not None
    assert old.recall.percent == pytest.approx((old_grid_percent,) * 3, abs=1e-12)
