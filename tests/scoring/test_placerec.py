"""Metric place recognition, paper mode and strict mode (DESIGN.md §4.8), with hand-derived values,
generated sessions, invariances and the literal per-localization baseline as an oracle."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.scoring.errors import PlaceRecognitionError
from app.scoring.geometry import R_C_CP, rot_z
from app.scoring.interpolation import interpolate_se3
from app.scoring.placerec import (
    MAX_PRF_BINS,
    PlaceRecMode,
    PlaceRecOptions,
    evaluate_place_recognition,
    pool_place_recognition,
    prf_histogram,
    sandwich_rule,
)
from app.scoring.trajectory import Trajectory

S = 1_000_000_000
ROOT = Path(__file__).resolve().parents[2]


def _literal() -> ModuleType:
    path = ROOT / "bench" / "baselines" / "placerec_literal.py"
    spec = importlib.util.spec_from_file_location("placerec_literal", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


LITERAL = _literal()


def camera_trajectory(t_s: list[float] | np.ndarray, xyz: np.ndarray, R_XCp: np.ndarray) -> Trajectory:
    """Camera poses T_XC from pseudo-camera rotations: R_XC = R_XCp R_C_Cp^T."""
    t = np.round(np.asarray(t_s, dtype=np.float64) * S).astype(np.int64)
    R_XC = R_XCp @ R_C_CP.T
    return Trajectory.create(t, np.asarray(xyz, dtype=np.float64), Rotation.from_matrix(R_XC).as_quat())


def planar(
    t_s: list[float], x: list[float], y: list[float] | None = None, yaw: list[float] | None = None
) -> Trajectory:
    n = len(t_s)
    xyz = np.column_stack([x, y if y is not None else np.zeros(n), np.zeros(n)])
    return camera_trajectory(
        t_s, xyz, rot_z(np.asarray(yaw if yaw is not None else np.zeros(n), dtype=float))
    )


def straight_reference() -> Trajectory:
    """The toy reference: 0 .. 4 m along x over 1 .. 5 s, one sample a second."""
    return planar([1, 2, 3, 4, 5], [0, 1, 2, 3, 4])


def on_reference(ref: Trajectory, t_s: list[float]) -> Trajectory:
    """Perfect localizations (G = W) at the given times, by interpolating the reference."""
    t = np.round(np.asarray(t_s) * S).astype(np.int64)
    at = interpolate_se3(ref.t_ns, ref.positions, ref.quat_xyzw, t)
    inside = at.valid
    q = np.where(inside[:, None], at.quat_xyzw, [0.0, 0.0, 0.0, 1.0])
    p = np.where(inside[:, None], at.positions, 0.0)
    return Trajectory.create(t, p, q)


def with_pose(
    traj: Trajectory, index: int, position: np.ndarray | None = None, R_extra: np.ndarray | None = None
) -> Trajectory:
    """A copy with pose `index` moved by `position` (added) and/or rotated by `R_extra` (right)."""
    p = traj.positions.copy()
    R = traj.rotations()
    if position is not None:
        p[index] += position
    if R_extra is not None:
        R[index] = R[index] @ R_extra
    return Trajectory.create(traj.t_ns, p, Rotation.from_matrix(R).as_quat())


# ---------------------------------------------------------------------------- generated sessions


def make_session(
    seed: int,
    *,
    n_ref: int = 1200,
    rate_hz: float = 50.0,
    loc_period_s: float = 0.5,
    noise_m: float = 0.03,
    noise_deg: float = 0.5,
    tilt_deg: float = 0.5,
    outliers: tuple[int, ...] = (),
    gravity_flips: tuple[int, ...] = (),
    outside: int = 0,
    on_stamps: int = 0,
) -> tuple[Trajectory, Trajectory, np.ndarray]:
    """A DRIVE-like session: ~1 m/s planar motion with turns and a stop, a reference at `rate_hz`,
    localizations every `loc_period_s` (off the stamps unless `on_stamps`) in a random planar map
    frame G with small noise; `outliers` get gross errors, `gravity_flips` a 90 deg roll;
    `outside` localizations before and after the reference. Returns (reference, locs, T_GW)."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    t_ref = 100.0 + np.arange(n_ref) * dt
    turn = rng.normal(0.0, 0.01, n_ref)
    turn[rng.choice(n_ref, 3, replace=False)] += rng.choice([-1.0, 1.0], 3) * 1.2  # sharp turns
    heading = np.cumsum(turn)
    speed = np.clip(1.0 + rng.normal(0.0, 0.1, n_ref), 0.0, None)
    speed[n_ref // 3 : n_ref // 3 + int(2 * rate_hz)] = 0.0  # a 2 s stop
    xy = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * (speed * dt)[:, None], axis=0)
    xyz = np.column_stack([xy, 0.4 + 0.005 * rng.normal(size=n_ref)])
    tilt = np.radians(tilt_deg) * rng.normal(size=(n_ref, 2))
    R_WCp = Rotation.from_euler("ZYX", np.column_stack([heading, tilt])).as_matrix()
    ref = camera_trajectory(t_ref, xyz, R_WCp)

    t_loc = np.arange(t_ref[0] + 0.3, t_ref[-1], loc_period_s) + rng.uniform(0, 0.01, 1)
    t_ns = np.round(t_loc * S).astype(np.int64)
    if on_stamps:
        picks = rng.choice(np.arange(1, t_ns.size - 1), on_stamps, replace=False)
        t_ns[picks] = ref.t_ns[np.searchsorted(ref.t_ns, t_ns[picks])]
        t_ns = np.unique(t_ns)
    at = interpolate_se3(ref.t_ns, ref.positions, ref.quat_xyzw, t_ns)
    psi = rng.uniform(-math.pi, math.pi)
    T_GW = np.eye(4)
    T_GW[:3, :3] = rot_z(np.array([psi]))[0]
    T_GW[:3, 3] = [rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-1, 1)]
    n = t_ns.size
    p_G = at.positions @ T_GW[:3, :3].T + T_GW[:3, 3] + rng.normal(0.0, noise_m, (n, 3))
    noise = Rotation.from_rotvec(rng.normal(0.0, math.radians(noise_deg), (n, 3))).as_matrix()
    R_G = T_GW[:3, :3] @ at.rotations @ noise
    for i in outliers:
        p_G[i] += rng.choice([-1.0, 1.0], 3) * rng.uniform(4.0, 15.0, 3)
        R_G[i] = rot_z(np.array([rng.uniform(0.5, 2.5)]))[0] @ R_G[i]
    flip = Rotation.from_euler("x", 90, degrees=True).as_matrix() @ R_C_CP.T  # roll of Cp, in C
    for i in gravity_flips:
        R_G[i] = R_G[i] @ R_C_CP @ flip
    if outside:
        before = ref.t_ns[0] - S * np.arange(outside, 0, -1)
        after = ref.t_ns[-1] + S * np.arange(1, outside + 1)
        t_ns = np.concatenate([before, t_ns, after])
        p_G = np.concatenate([np.zeros((outside, 3)), p_G, np.zeros((outside, 3))])
        eye = np.repeat(np.eye(3)[None], outside, axis=0)
        R_G = np.concatenate([eye, R_G, eye])
    loc = Trajectory.create(t_ns, p_G, Rotation.from_matrix(R_G).as_quat())
    return ref, loc, T_GW


def evaluate(ref: Trajectory, loc: Trajectory, **options: object) -> object:
    return evaluate_place_recognition(ref, loc, PlaceRecOptions(**options), reference_is_ground_truth=False)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- s_PRF (eq. 6)


def test_s_prf_is_zero_for_one_localization_per_bin() -> None:
    # L = 4 m, Δ = 2.5 m: m = 2 bins; t = 1.5 s -> d = 0.5 (bin 0), t = 3.5 s -> d = 2.5 (bin 1).
    ref = straight_reference()
    r = evaluate_place_recognition(ref, on_reference(ref, [1.5, 3.5]), PlaceRecOptions(interval_m=2.5))
    assert r.figure.bin_counts.tolist() == [1, 1]
    assert r.s_prf == 0.0
    assert r.n_fp == 0.0 and r.weights.tolist() == [0.0, 0.0]


def test_s_prf_is_one_third_for_counts_one_and_two() -> None:
    # bins [1, 2]: mean 1.5, population std 0.5 -> s_PRF = 0.5 / 1.5 = 1/3; eq. 6 literally:
    # sqrt(((1 - 1.5)^2 + (2 - 1.5)^2) / 2) / (3 / 2) = 1/3.
    ref = straight_reference()
    r = evaluate_place_recognition(ref, on_reference(ref, [1.5, 3.5, 4.5]), PlaceRecOptions(interval_m=2.5))
    assert r.figure.bin_counts.tolist() == [1, 2]
    assert r.s_prf == pytest.approx(1.0 / 3.0, rel=1e-15)


def test_a_localization_outside_the_reference_is_ignored_by_s_prf_but_counted() -> None:
    ref = straight_reference()
    r = evaluate_place_recognition(
        ref, on_reference(ref, [1.5, 3.5, 4.5, 5.5]), PlaceRecOptions(interval_m=2.5)
    )
    assert r.figure.bin_counts.tolist() == [1, 2]
    assert r.s_prf == pytest.approx(1.0 / 3.0, rel=1e-15)
    assert r.n_p == 4 and r.n_fp == 0.0 and r.n_tp == 4.0  # skipped: weight 0, a positive
    assert r.weights.tolist() == [0.0, 0.0, 0.0, 0.0]
    assert r.figure.has_reference.tolist() == [True, True, True, False]
    assert math.isnan(r.figure.distance_m[3])


def test_distance_exactly_m_delta_goes_to_the_last_bin() -> None:
    ref = straight_reference()  # L = 4 = 2 Δ for Δ = 2
    r = evaluate_place_recognition(ref, on_reference(ref, [1.0, 5.0]), PlaceRecOptions(interval_m=2.0))
    assert r.figure.distance_m.tolist() == [0.0, 4.0]
    assert r.figure.bin_counts.tolist() == [1, 1]
    assert r.figure.bin_edges_m.tolist() == [0.0, 2.0, 4.0]
    edges, counts = prf_histogram(np.array([0.0, 1.999, 2.0, 4.0]), 4.0, 2.0)
    assert edges.tolist() == [0.0, 2.0, 4.0]
    assert counts.tolist() == [2, 2]


def test_zero_path_length_gives_one_bin() -> None:
    ref = planar([1, 2, 3, 4, 5], [0, 0, 0, 0, 0])
    r = evaluate_place_recognition(ref, on_reference(ref, [2.0, 3.0, 4.5]))
    assert r.length_m == 0.0
    assert r.figure.bin_counts.tolist() == [3]
    assert r.s_prf == 0.0
    assert r.n_tp_per_m is None
    assert r.n_tp_per_s == pytest.approx(3.0 / 4.0, rel=1e-15)


def test_no_true_positive_in_range_makes_s_prf_null_with_a_reason() -> None:
    ref = straight_reference()
    outside = evaluate_place_recognition(ref, on_reference(ref, [0.5, 5.5]))
    assert outside.s_prf is None and outside.s_prf_reason is not None
    assert "time range" in outside.s_prf_reason
    assert outside.to_dict()["s_prf"] is None
    empty = evaluate_place_recognition(
        ref, Trajectory.create(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4)))
    )
    assert empty.s_prf is None and empty.s_prf_reason == "no localizations"
    assert empty.n_p == 0 and empty.n_tp == 0.0 and empty.weights.shape == (0,)
    # both localizations fail the gravity check: N_tp = 0 -> null as well
    roll = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    locs = on_reference(ref, [1.5, 3.5])
    locs = with_pose(
        with_pose(locs, 0, R_extra=R_C_CP @ roll @ R_C_CP.T), 1, R_extra=R_C_CP @ roll @ R_C_CP.T
    )
    flipped = evaluate_place_recognition(ref, locs)
    assert flipped.n_fp == 2.0 and flipped.n_tp == 0.0 and flipped.s_prf is None


# ---------------------------------------------------------------------------- the checks


def test_fewer_than_two_localizations_check_nothing() -> None:
    ref = straight_reference()
    roll = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    one = with_pose(on_reference(ref, [2.5]), 0, R_extra=R_C_CP @ roll @ R_C_CP.T)  # would fail gravity
    r = evaluate_place_recognition(ref, one)
    assert r.weights.tolist() == [0.0] and r.n_fp == 0.0 and r.n_tp == 1.0
    assert r.chain.pairs.shape == (0, 2)


def test_a_gravity_flipped_localization_counts_exactly_one_outlier() -> None:
    ref = straight_reference()
    roll = Rotation.from_euler("x", 90, degrees=True).as_matrix()  # about the pseudo-camera's x
    locs = with_pose(on_reference(ref, [1.5, 2.0, 2.5, 3.0, 3.5]), 2, R_extra=R_C_CP @ roll @ R_C_CP.T)
    r = evaluate_place_recognition(ref, locs)
    assert r.weights.tolist() == [0.0, 0.0, 1.0, 0.0, 0.0]
    assert r.n_fp == 1.0 and r.n_tp == 4.0
    assert r.gravity_failed.tolist() == [False, False, True, False, False]
    # the chain skips it: 1 -> 3 is tested directly, and passes
    assert r.chain.pairs.tolist() == [[0, 1], [1, 3], [3, 4]]
    assert not r.chain.failed.any()


@pytest.mark.parametrize(("tilt_deg", "fails"), [(14.9, False), (15.1, True)])
def test_gravity_threshold_is_strict_at_fifteen_degrees(tilt_deg: float, fails: bool) -> None:
    ref = straight_reference()
    pitch = Rotation.from_euler("y", tilt_deg, degrees=True).as_matrix()
    locs = with_pose(on_reference(ref, [1.5, 2.5, 3.5]), 1, R_extra=R_C_CP @ pitch @ R_C_CP.T)
    r = evaluate_place_recognition(ref, locs)
    assert bool(r.gravity_failed[1]) is fails


def test_a_single_gross_outlier_counts_one_and_is_the_only_false_positive() -> None:
    ref = straight_reference()
    locs = with_pose(on_reference(ref, [1.5, 2.0, 2.5, 3.0, 3.5]), 2, position=np.array([0.0, 5.0, 0.0]))
    r = evaluate_place_recognition(ref, locs)
    # pairs (1, 2) and (2, 3) fail: 0.5 to each end; the outlier collects 1.0
    assert r.chain.failed.tolist() == [False, True, True, False]
    assert r.weights.tolist() == [0.0, 0.5, 1.0, 0.5, 0.0]
    assert r.n_fp == 1.0 and r.n_tp == 4.0
    assert r.figure.true_positive.tolist() == [True, True, False, True, True]
    assert r.chain.distance[1] > 20.0 and r.chain.distance[0] < 1e-6
    details = r.details()
    assert (details["gravity_failures"], details["pairs_tested"], details["pairs_failed"]) == (0, 4, 2)
    fig = details["figure"]
    assert fig["true_positive"] == [True, True, False, True, True]
    assert fig["distance_m"] == pytest.approx([0.5, 1.0, 1.5, 2.0, 2.5], abs=1e-15)
    assert fig["loc_y_G"][2] == pytest.approx(5.0, abs=1e-12) and fig["ref_y_W"][2] == pytest.approx(
        0.0, abs=1e-12
    )
    assert fig["bin_counts"] == [4] and sum(fig["bin_counts"]) == 4  # L = 4 m < Δ: one bin, the 4 TPs


def test_the_anchor_moves_on_after_a_failed_pair() -> None:
    # An outlier at the end: its pair fails, and no pair starts at the previous anchor again.
    ref = straight_reference()
    locs = with_pose(on_reference(ref, [1.5, 2.5, 3.5]), 2, position=np.array([3.0, 0.0, 0.0]))
    r = evaluate_place_recognition(ref, locs)
    assert r.chain.pairs.tolist() == [[0, 1], [1, 2]]
    assert r.weights.tolist() == [0.0, 0.5, 0.5]
    assert r.n_fp == 0.5


def test_paper_and_strict_modes_differ_on_a_borderline_pair() -> None:
    # Straight 1 m between two stamps: Sigma_xx = a^2 + 2 (0.1)^2 = 0.0209, decoupled from y and
    # theta. A localization 5 sigma too far forward: d = 5 passes sqrt-gating (5 < 9.348) but
    # fails the textbook test (d^2 = 25 > 9.348).
    ref = straight_reference()
    offset = 5.0 * math.sqrt(0.03**2 + 2 * 0.1**2)
    locs = with_pose(on_reference(ref, [2.0, 3.0]), 1, position=np.array([offset, 0.0, 0.0]))
    paper = evaluate_place_recognition(ref, locs, PlaceRecOptions(mode=PlaceRecMode.PAPER))
    strict = evaluate_place_recognition(ref, locs, PlaceRecOptions(mode="strict"))  # type: ignore[arg-type]
    assert paper.chain.distance[0] == pytest.approx(5.0, rel=1e-12)
    assert paper.chain.covariance[0, 0, 0] == pytest.approx(0.0209, rel=1e-12)
    assert paper.n_fp == 0.0 and paper.weights.tolist() == [0.0, 0.0]
    assert strict.n_fp == 0.5 and strict.weights.tolist() == [0.5, 0.5]
    assert paper.to_dict()["mode"] == "paper" and strict.to_dict()["mode"] == "strict"


# ---------------------------------------------------------------------------- sandwich rule


@pytest.mark.parametrize(
    ("weights", "expected"),
    [
        ([1, 1, 1], [1, 0, 1]),
        ([1, 1, 1, 1], [1, 0, 1, 1]),
        ([1, 1, 1, 1, 1], [1, 0, 1, 0, 1]),
        ([1, 1, 0.5, 1, 1], [1, 1, 0.5, 1, 1]),
        ([0, 1, 1, 1, 0, 1, 1, 1], [0, 1, 0, 1, 0, 1, 0, 1]),
        ([1, 1], [1, 1]),
        ([0.5, 1, 1, 1, 0.5], [0.5, 1, 0, 1, 0.5]),
    ],
)
def test_sandwich_rule_cases(weights: list[float], expected: list[float]) -> None:
    assert sandwich_rule(np.array(weights, dtype=float)).tolist() == expected


def test_sandwich_rule_equals_the_sequential_loop() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        w = rng.choice([0.0, 0.5, 1.0], size=int(rng.integers(0, 30)), p=[0.2, 0.2, 0.6])
        loop = w.tolist()
        for k in range(2, len(loop)):
            if loop[k - 2] == 1.0 and loop[k - 1] == 1.0 and loop[k] == 1.0:
                loop[k - 1] = 0.0
        assert sandwich_rule(w).tolist() == loop


def test_sandwich_rule_runs_over_skipped_localizations_in_input_order() -> None:
    # Three gravity failures around a localization without reference pose: weights 1, 1, 0, 1 ->
    # the skipped one (weight 0) breaks the run, nothing is zeroed; three in a row are.
    ref = straight_reference()
    roll = R_C_CP @ Rotation.from_euler("x", 90, degrees=True).as_matrix() @ R_C_CP.T
    locs = on_reference(ref, [1.5, 2.0, 2.5, 3.0, 3.5])
    for i in (0, 1, 2):
        locs = with_pose(locs, i, R_extra=roll)
    r = evaluate_place_recognition(ref, locs)
    assert r.weights.tolist() == [1.0, 0.0, 1.0, 0.0, 0.0]
    assert r.n_fp == 3.0  # N_fp counts failures, not weights (as the authors do)


# ---------------------------------------------------------------------------- Table III identities


def test_table_three_identities() -> None:
    ref, loc, _ = make_session(5, outliers=(7, 20), gravity_flips=(12,), outside=1)
    r = evaluate_place_recognition(ref, loc)
    assert r.n_tp == r.n_p - r.n_fp
    assert r.n_tp_per_m is not None
    assert r.n_tp_per_m * r.length_m == pytest.approx(r.n_tp, rel=1e-14)
    assert r.n_tp_per_s * r.duration_s == pytest.approx(r.n_tp, rel=1e-14)
    assert r.length_m == pytest.approx(ref.path_length_m(), rel=1e-13)
    assert r.duration_s == (int(ref.t_ns[-1]) - int(ref.t_ns[0])) / 1e9
    assert r.n_fp == 3.0  # one gravity failure + two isolated outliers x (2 pairs x 0.5)
    d = r.to_dict()
    assert list(d) == [
        "mode",
        "n_p",
        "n_fp",
        "n_tp",
        "n_tp_per_m",
        "n_tp_per_s",
        "s_prf",
        "interval_m",
        "length_m",
        "duration_s",
        "weights",
        "recall",
    ]
    assert len(d["weights"]) == r.n_p


def straight_session(
    length_m: float, duration_s: float, loc_times_s: np.ndarray
) -> tuple[Trajectory, Trajectory]:
    """A straight constant-speed reference (10 Hz plus a last sample at `duration_s`) and perfect
    localizations at the given times."""
    t = np.append(np.arange(0.0, duration_s, 0.1), duration_s)
    ref = planar(t.tolist(), (t * (length_m / duration_s)).tolist())
    return ref, on_reference(ref, loc_times_s.tolist())


def test_reproduces_table_three_row_with_two_localizations() -> None:
    # B2_F1 2018-11-22_17-29-21: 2 localizations, 0 outliers, L = 232.11 m -> m = 47 bins holding
    # two singletons: mean 2/47, std sqrt(90)/47, s_PRF = sqrt(90)/2 = 4.743 (the paper's value).
    ref, loc = straight_session(232.11, 208.06, np.array([50.0, 150.0]))
    r = evaluate_place_recognition(ref, loc)
    assert r.figure.bin_counts.shape == (47,)
    assert r.s_prf == pytest.approx(math.sqrt(90) / 2, rel=1e-12)
    assert f"{r.s_prf:.3f}" == "4.743"
    assert f"{r.n_tp_per_m:.3f}" == "0.009" and f"{r.n_tp_per_s:.3f}" == "0.010"


def test_reproduces_table_three_normalisations_with_fractional_outliers() -> None:
    # B2_F1 2018-09-21_14-46-46: 605 localizations, 2.5 outliers, L = 500.90 m, t_n = 1077.07 s ->
    # N_tp/L = 1.203, N_tp/t_n = 0.559. Here 2.5 = a gravity failure (1) + a gross outlier inside
    # the chain (2 failed pairs) + a gross last localization (1 failed pair).
    ref, loc = straight_session(500.90, 1077.07, np.linspace(1.0, 1076.0, 605))
    roll = R_C_CP @ Rotation.from_euler("x", 90, degrees=True).as_matrix() @ R_C_CP.T
    loc = with_pose(loc, 300, R_extra=roll)
    loc = with_pose(loc, 100, position=np.array([0.0, 6.0, 0.0]))
    loc = with_pose(loc, 604, position=np.array([0.0, -6.0, 0.0]))
    r = evaluate_place_recognition(ref, loc)
    assert (r.n_p, r.n_fp, r.n_tp) == (605, 2.5, 602.5)
    assert r.length_m == pytest.approx(500.90, rel=1e-12) and r.duration_s == 1077.07
    assert (f"{r.n_tp_per_m:.3f}", f"{r.n_tp_per_s:.3f}") == ("1.203", "0.559")
    assert r.weights[[99, 100, 101, 300, 603, 604]].tolist() == [0.5, 1.0, 0.5, 1.0, 0.5, 0.5]


# ---------------------------------------------------------------------------- generated sessions


@pytest.mark.parametrize("seed", range(4))
def test_clean_generated_localizations_have_no_false_positive(seed: int) -> None:
    ref, loc, _ = make_session(seed, on_stamps=5)
    r = evaluate_place_recognition(ref, loc)
    assert r.n_fp == 0.0
    assert not r.weights.any()
    assert r.chain.distance.max() < 9.348 / 2


@pytest.mark.parametrize("seed", range(4))
def test_injected_gross_outliers_are_found(seed: int) -> None:
    outliers = (5, 17, 30, 44)
    ref, loc, _ = make_session(seed, outliers=outliers)
    r = evaluate_place_recognition(ref, loc)
    assert r.n_fp == float(len(outliers))
    assert np.flatnonzero(~r.figure.true_positive).tolist() == list(outliers)
    assert sorted(np.flatnonzero(r.weights == 0.5).tolist()) == sorted(
        [i + d for i in outliers for d in (-1, 1)]
    )


def test_a_rigid_planar_change_of_the_map_frame_changes_nothing() -> None:
    ref, loc, _ = make_session(9, outliers=(6, 25), gravity_flips=(14,), outside=2)
    change = np.eye(4)
    change[:3, :3] = rot_z(np.array([2.1]))[0]
    change[:3, 3] = [-123.4, 56.7, 1.5]
    moved = Trajectory.from_poses(loc.t_ns, change @ loc.poses())
    queries = loc.t_ns[2:-2]  # the localizations' own frames, so recall is not trivially 0
    a = evaluate_place_recognition(ref, loc, query_t_ns=queries)
    b = evaluate_place_recognition(ref, moved, query_t_ns=queries)
    assert a.chain.pairs.shape[0] > 40
    assert np.array_equal(a.weights, b.weights)
    assert (a.n_fp, a.n_tp, a.s_prf) == (b.n_fp, b.n_tp, b.s_prf)
    assert np.allclose(a.chain.distance, b.chain.distance, rtol=1e-9, atol=1e-12)
    assert a.recall is not None and b.recall is not None
    assert a.recall.percent == b.recall.percent and a.recall.localized[2] > 40
    assert a.recall.T_WG is not None and b.recall.T_WG is not None
    assert np.allclose(b.recall.T_WG @ change, a.recall.T_WG, atol=1e-9)  # T_WG' = T_WG G'G^-1


# ---------------------------------------------------------------------------- vs the literal baseline


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("mode", ["paper", "strict"])
def test_vectorised_equals_the_literal_transcription(seed: int, mode: str) -> None:
    ref, loc, _ = make_session(
        seed,
        n_ref=800 + 100 * seed,
        rate_hz=20.0 + 20 * (seed % 3),
        loc_period_s=0.3 + 0.4 * (seed % 2),
        outliers=(3, 4, 11, 20),  # an adjacent pair too
        gravity_flips=(8, 9, 10),  # a run for the sandwich rule
        outside=2,
        on_stamps=6,
        tilt_deg=2.0,
    )
    r = evaluate_place_recognition(
        ref, loc, PlaceRecOptions(mode=PlaceRecMode(mode)), reference_is_ground_truth=False
    )
    lit = LITERAL.evaluate(
        ref.t_ns, ref.positions, ref.quat_xyzw, loc.t_ns, loc.positions, loc.quat_xyzw, mode=mode
    )
    assert r.weights.tolist() == lit["weights"]
    assert r.n_fp == lit["n_fp"] and r.n_tp == lit["n_tp"]
    assert len(lit["distances"]) == r.chain.distance.shape[0] > 10
    # Sigma agrees to rounding, measured against each matrix's largest entry (its off-diagonals
    # are sums that nearly cancel). d inherits delta's conditioning: delta is a ~cm difference of
    # poses up to ~100 m from the map origin, so 1e-16 relative rotation rounding shows at ~1e-12.
    sigma_lit = np.array(lit["covariances"])
    scale = np.abs(sigma_lit).max(axis=(1, 2))[:, None, None]
    assert (np.abs(r.chain.covariance - sigma_lit) <= 1e-12 * scale).all()
    assert np.allclose(r.chain.distance, lit["distances"], rtol=1e-11, atol=1e-11)
    assert r.length_m == pytest.approx(lit["length_m"], rel=1e-13)
    assert r.duration_s == lit["duration_s"]
    assert r.figure.bin_counts.tolist() == lit["bins"]
    assert r.s_prf == pytest.approx(lit["s_prf"], rel=1e-13)


@pytest.mark.parametrize("seed", range(40))
def test_vectorised_equals_literal_on_irregular_small_cases(seed: int) -> None:
    # Irregular stamps, several localizations inside one sample interval, some exactly on stamps
    # (including the first and last), some outside, large turns, tilt and gross errors: every
    # branch of the pose-list bookkeeping of step 6.
    rng = np.random.default_rng(1000 + seed)
    n_ref = int(rng.integers(2, 25))
    t_ref = np.cumsum(rng.integers(1, 4 * S, n_ref)).astype(np.int64)
    yaw = np.cumsum(rng.normal(0.0, 0.8, n_ref))
    tilt = rng.normal(0.0, 0.05, (n_ref, 2))
    R_WCp = Rotation.from_euler("ZYX", np.column_stack([yaw, tilt])).as_matrix()
    xyz = np.cumsum(rng.normal(0.0, 1.0, (n_ref, 3)) * [1.0, 1.0, 0.05], axis=0)
    ref = camera_trajectory(t_ref / S, xyz, R_WCp)
    ref = Trajectory.create(t_ref, ref.positions, ref.quat_xyzw)
    span = (int(t_ref[0]) - S, int(t_ref[-1]) + S)
    t_loc = np.concatenate([rng.integers(*span, int(rng.integers(0, 12))), rng.choice(t_ref, min(n_ref, 4))])
    if n_ref > 1:  # a burst inside one sample interval
        i = int(rng.integers(0, n_ref - 1))
        t_loc = np.concatenate([t_loc, rng.integers(t_ref[i] + 1, t_ref[i + 1], 3)])
    t_loc = np.unique(t_loc)
    at = interpolate_se3(ref.t_ns, ref.positions, ref.quat_xyzw, t_loc)
    inside = at.valid[:, None]
    p_G = np.where(inside, at.positions, 0.0) + rng.normal(0.0, 0.05, (t_loc.size, 3))
    R_G = np.where(inside[:, :, None], at.rotations, np.eye(3))
    gross = rng.random(t_loc.size) < 0.2
    p_G[gross] += rng.normal(0.0, 3.0, (int(gross.sum()), 3))
    loc = Trajectory.create(t_loc, p_G, Rotation.from_matrix(R_G).as_quat())  # at.rotations: R_WC
    for mode in ("paper", "strict"):
        r = evaluate_place_recognition(
            ref,
            loc,
            PlaceRecOptions(mode=PlaceRecMode(mode), interval_m=1.5),
            reference_is_ground_truth=False,
        )
        lit = LITERAL.evaluate(
            ref.t_ns,
            ref.positions,
            ref.quat_xyzw,
            loc.t_ns,
            loc.positions,
            loc.quat_xyzw,
            mode=mode,
            interval_m=1.5,
        )
        assert r.chain.pairs.shape[0] == len(lit["distances"]) >= 1  # the chain is exercised
        assert r.weights.tolist() == lit["weights"]
        assert r.n_fp == lit["n_fp"]
        sigma_lit = np.array(lit["covariances"]).reshape(-1, 3, 3)
        scale = np.abs(sigma_lit).max(axis=(1, 2), initial=0.0)[:, None, None]
        assert (np.abs(r.chain.covariance - sigma_lit) <= 1e-12 * scale).all()
        assert np.allclose(r.chain.distance, lit["distances"], rtol=1e-11, atol=1e-11)
        assert r.figure.bin_counts.tolist() == lit["bins"]
        assert r.s_prf == (pytest.approx(lit["s_prf"], rel=1e-13) if lit["s_prf"] is not None else None)


# ---------------------------------------------------------------------------- errors, pooling


def test_unusable_input_raises_place_recognition_error() -> None:
    ref = straight_reference()
    with pytest.raises(PlaceRecognitionError, match="at least 2 poses"):
        evaluate_place_recognition(ref.subset(np.array([0])), on_reference(ref, [1.5]))
    backwards = Trajectory.create(ref.t_ns[::-1].copy(), ref.positions, ref.quat_xyzw)
    with pytest.raises(PlaceRecognitionError, match="increase strictly"):
        evaluate_place_recognition(backwards, on_reference(ref, [1.5]))
    with pytest.raises(PlaceRecognitionError, match="interval_m"):
        PlaceRecOptions(interval_m=0.0)
    with pytest.raises(PlaceRecognitionError, match="gravity_deg"):
        PlaceRecOptions(gravity_deg=float("nan"))
    with pytest.raises(PlaceRecognitionError, match="paper, strict"):
        PlaceRecOptions(mode="loose")  # type: ignore[arg-type]


def test_pooling_sums_counts_and_divides_sums() -> None:
    results = [evaluate_place_recognition(*make_session(s, outliers=(5,))[:2]) for s in (1, 2)]
    pooled = pool_place_recognition(results)
    n_tp = sum(r.n_tp for r in results)
    assert pooled["n_tp"] == n_tp and pooled["n_p"] == sum(r.n_p for r in results)
    assert pooled["n_tp_per_m"] == pytest.approx(n_tp / sum(r.length_m for r in results), rel=1e-15)
    assert pooled["n_tp_per_s"] == pytest.approx(n_tp / sum(r.duration_s for r in results), rel=1e-15)
    assert pooled["s_prf_mean"] == pytest.approx(np.mean([r.s_prf for r in results]), rel=1e-15)
    recalls = [r.recall for r in results]
    assert pooled["recall"]["queries"] == sum(rc.queries for rc in recalls if rc is not None)
    with pytest.raises(PlaceRecognitionError):
        pool_place_recognition([])


@pytest.mark.parametrize("interval_m", [1e-300, 5e-324, 29.9 / (MAX_PRF_BINS + 1)])
def test_an_absurd_bin_count_is_a_place_recognition_error_not_a_crash(interval_m: float) -> None:
    ref = planar([0.0, 29.9], [0.0, 29.9])
    loc = planar([5.0, 6.0], [5.0, 6.0])
    with pytest.raises(PlaceRecognitionError, match=r"option interval_m: .* choose a larger interval_m"):
        evaluate_place_recognition(ref, loc, PlaceRecOptions(interval_m=interval_m))
    with pytest.raises(PlaceRecognitionError, match=r"more than 1e\+07"):
        prf_histogram(np.array([1.0]), 29.9, interval_m)


def test_the_largest_allowed_bin_count_is_built() -> None:
    edges, counts = prf_histogram(np.array([0.0, 1.0]), 1.0, 1.0 / MAX_PRF_BINS)
    assert counts.shape == (MAX_PRF_BINS,) and edges.shape == (MAX_PRF_BINS + 1,)
    assert int(counts.sum()) == 2 and counts[0] == 1 and counts[-1] == 1
