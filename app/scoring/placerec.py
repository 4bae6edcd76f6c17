"""Metric place recognition: the paper's metrics exactly (§V-A, eqs. 1–6), a strict variant and
absolute recall (DESIGN.md §4.8).

Inputs are camera poses: localizations `T_GC(t_k)` in the map frame G and a reference `T_WC(t)`
(the session's ground truth or wheel odometry); both worlds have z against gravity. `paper` mode
reproduces the authors' reference implementation (segway_DRIVE_benchmark,
`scripts/variance_localization_frequency.py`) step by step, without its ROS tf buffer artefact.

Frames: `Cp` is the pseudo-camera (x forward, y left, z up), `T_GCp = T_GC T_C_Cp`. Times are int64
ns. Every step is batched over the localizations and the reference samples; see `placerec_model`
for how the odometry covariances of all localization intervals are computed at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.scoring.errors import PlaceRecognitionError
from app.scoring.geometry import R_C_CP, T_C_CP, quat_to_matrix, se3_from_rt, se3_inverse
from app.scoring.interpolation import interpolate_se3
from app.scoring.options import (
    CHI2_3DOF_0975,
    RECALL_MIN_INLIERS,
    RECALL_THRESHOLDS,
    PlaceRecMode,
    PlaceRecOptions,
)
from app.scoring.placerec_model import (
    authors_yaw_of_matrix,
    interval_covariances,
    reference_steps,
    tf_quaternion_from_matrix,
)
from app.scoring.placerec_recall import AbsoluteRecall, absolute_recall, select_query_frames
from app.scoring.trajectory import NS_PER_S, Trajectory
from app.scoring.types import BoolArray, FloatArray, IntArray

__all__ = [
    "CHI2_3DOF_0975",
    "MAX_PRF_BINS",
    "RECALL_MIN_INLIERS",
    "RECALL_THRESHOLDS",
    "AbsoluteRecall",
    "ChainTest",
    "PlaceRecFigure",
    "PlaceRecMode",
    "PlaceRecOptions",
    "PlaceRecResult",
    "evaluate_place_recognition",
    "odometry_reference",
    "pool_place_recognition",
    "select_query_frames",
]


MAX_PRF_BINS = 10_000_000
"""Most s_PRF bins (ceil(L / Δ)) the evaluation builds: 10^7 bins of 5 m are 50 000 km of path, so
more means a bin length far too small for the path, not a real session."""


@dataclass(frozen=True, eq=False)
class PlaceRecFigure:
    """Data of the paper's Fig. 4 for N localizations and m distance bins.

    - `loc_xy_map`        (N, 2) localization positions in the map frame G (m)
    - `ref_xy_world`        (N, 2) reference positions at the localization times (m); NaN outside
    - `distance_m`      (N,) distance along the reference path at t_k (m); NaN outside its range
    - `has_reference`   (N,) bool: t_k lies in the reference's time range
    - `true_positive`   (N,) bool: weight < 1
    - `bin_edges_m`     (m + 1,) edges iΔ (the last bin also holds d = mΔ)
    - `bin_counts`      (m,) true positives per bin (the l_i of eq. 6)
    """

    loc_xy_map: FloatArray
    ref_xy_world: FloatArray
    distance_m: FloatArray
    has_reference: BoolArray
    true_positive: BoolArray
    bin_edges_m: FloatArray
    bin_counts: IntArray

    def to_dict(self) -> dict[str, Any]:
        def nullable(values: FloatArray) -> list[Any]:
            return [None if not math.isfinite(x) else float(x) for x in values.ravel()]

        return {
            "loc_x_G": self.loc_xy_map[:, 0].tolist(),
            "loc_y_G": self.loc_xy_map[:, 1].tolist(),
            "ref_x_W": nullable(self.ref_xy_world[:, 0]),
            "ref_y_W": nullable(self.ref_xy_world[:, 1]),
            "distance_m": nullable(self.distance_m),
            "true_positive": self.true_positive.tolist(),
            "bin_edges_m": self.bin_edges_m.tolist(),
            "bin_counts": self.bin_counts.tolist(),
        }


@dataclass(frozen=True, eq=False)
class ChainTest:
    """The chain of consecutive gravity-passing localizations (M = pairs).

    - `pairs`       (M, 2) indices (anchor a, k) into the localizations
    - `delta`       (M, 3) δ = (D_x m, D_y m, yaw(D) rad) of `D = T_loc T_ref^-1`
    - `covariance`  (M, 3, 3) Σ = Σ_odom(a -> k) + 2 diag(σ², σ², var_θ)
    - `distance`    (M,) sqrt(δ^T Σ^-1 δ) (the paper's statistic; strict mode squares it)
    - `failed`      (M,) bool under the result's mode
    """

    pairs: NDArray[np.intp]
    delta: FloatArray
    covariance: FloatArray
    distance: FloatArray
    failed: BoolArray


@dataclass(frozen=True, eq=False)
class PlaceRecResult:
    """The place-recognition metrics of one (mapping, test) session pair.

    `n_fp` and `n_tp` may be fractional (a failed pair counts 1/2). `n_tp_per_m` is None when the
    reference path has zero length; `s_prf` is None with `s_prf_reason` when no true positive lies
    in the reference's time range. `recall` is None unless the reference is the ground truth.
    """

    mode: PlaceRecMode
    options: PlaceRecOptions
    n_p: int
    n_fp: float
    n_tp: float
    n_tp_per_m: float | None
    n_tp_per_s: float
    s_prf: float | None
    s_prf_reason: str | None
    length_m: float
    duration_s: float
    weights: FloatArray
    gravity_failed: BoolArray
    chain: ChainTest
    recall: AbsoluteRecall | None
    figure: PlaceRecFigure
    failure_count: int

    @property
    def interval_m(self) -> float:
        return self.options.interval_m

    @property
    def n_gravity_failures(self) -> int:
        return int(self.gravity_failed.sum())

    @property
    def n_failed_pairs(self) -> int:
        return int(self.chain.failed.sum())

    def to_dict(self) -> dict[str, Any]:
        """Exactly the `drivebench placerec --json` object of DESIGN.md §9."""
        return {
            "mode": str(self.mode),
            "n_p": self.n_p,
            "n_fp": self.n_fp,
            "n_tp": self.n_tp,
            "n_tp_per_m": self.n_tp_per_m,
            "n_tp_per_s": self.n_tp_per_s,
            "s_prf": self.s_prf,
            "interval_m": float(self.options.interval_m),
            "length_m": self.length_m,
            "duration_s": self.duration_s,
            "weights": [float(w) for w in self.weights],
            "recall": self.recall.to_dict() if self.recall is not None else None,
        }

    def details(self) -> dict[str, Any]:
        """Everything beyond the §9 object, JSON-ready, for result pages and the paper's Fig. 4:
        why s_PRF is null, the outlier breakdown, the chain's distances, recall details and the
        per-localization positions with their true/false flag plus the histogram."""
        recall: dict[str, Any] | None = None
        if self.recall is not None:
            recall = {
                "localized": list(self.recall.localized),
                "answered": self.recall.answered,
                "inliers": self.recall.inliers,
                "min_inliers": self.options.recall_min_inliers,
                "T_WG": self.recall.T_WG.tolist() if self.recall.T_WG is not None else None,
                "T_WG_reason": self.recall.reason,
            }
        return {
            "s_prf_reason": self.s_prf_reason,
            "gravity_failures": self.n_gravity_failures,
            "pairs_tested": int(self.chain.pairs.shape[0]),
            "pairs_failed": self.n_failed_pairs,
            "mahalanobis_gate": self.options.mahalanobis_gate,
            "pair_distance": self.chain.distance.tolist(),
            "recall": recall,
            "figure": self.figure.to_dict(),
        }


def _check_trajectory(traj: Trajectory, what: str) -> None:
    if traj.t_ns.shape[0] > 1 and not bool(np.all(np.diff(traj.t_ns) > 0)):
        bad = int(np.flatnonzero(np.diff(traj.t_ns) <= 0)[0]) + 1
        raise PlaceRecognitionError(f"{what}: timestamps must increase strictly (pose {bad + 1})")
    for name, values in (("positions", traj.positions), ("quaternions", traj.quat_xyzw)):
        if not bool(np.all(np.isfinite(values))):
            bad = int(np.flatnonzero(~np.all(np.isfinite(values), axis=1))[0])
            raise PlaceRecognitionError(f"{what}: non-finite {name} at pose {bad + 1}")
    norms = np.linalg.norm(traj.quat_xyzw, axis=1)
    if traj.t_ns.shape[0] and not bool(np.all(norms > 0.5)):
        bad = int(np.flatnonzero(norms <= 0.5)[0])
        raise PlaceRecognitionError(f"{what}: quaternion of pose {bad + 1} is not a rotation")


def odometry_reference(odometry: Trajectory) -> Trajectory:
    """The session's wheel odometry as a place-recognition reference (DESIGN.md §4.8).

    `odometry.txt` holds `T_C(t0)C`: camera poses in the first camera frame, whose z axis points
    forward, not against gravity, so every localization would fail the gravity check against it.
    The authors' encoder reference is `T_Cp0_C`, the same poses expressed in the pseudo-camera
    frame at t0 (x forward, y left, z up): `T_Cp0_C = T_C_Cp^-1 · T_C0_C`, applied to every pose
    (positions (N, 3) and rotations at once). Stamps are unchanged; path length and time span too.
    """
    if len(odometry) == 0:
        return odometry
    T_Cp_C = se3_inverse(T_C_CP[None])  # (1, 4, 4)
    return Trajectory.from_poses(odometry.t_ns, T_Cp_C @ odometry.poses())


def pseudo_camera(traj: Trajectory) -> tuple[FloatArray, FloatArray]:
    """(positions (N, 3), rotations (N, 3, 3)) of `T_XCp = T_XC T_C_Cp` (same origin as C)."""
    q = traj.quat_xyzw / np.linalg.norm(traj.quat_xyzw, axis=1, keepdims=True)
    R = quat_to_matrix(q) @ R_C_CP if q.shape[0] else np.zeros((0, 3, 3))
    return np.array(traj.positions, dtype=np.float64), R


def sandwich_rule(weights: FloatArray) -> FloatArray:
    """DESIGN.md §4.8 step 7, vectorised: for k = 2 ... N-1 ascending, in place, if weights k-2,
    k-1 and k are all 1.0, set weight k-1 to 0.

    Within a run of 1.0s starting at p with length r the sequential rule zeroes p+1, p+3, ... up
    to p+r-2 (a zeroed weight breaks the next window), which is what is computed here.
    """
    w = np.array(weights, dtype=np.float64)
    n = w.shape[0]
    if n < 3:
        return w
    one = w == 1.0
    idx = np.arange(n)
    starts = one & ~np.concatenate([[False], one[:-1]])
    ends = one & ~np.concatenate([one[1:], [False]])
    run_start = np.maximum.accumulate(np.where(starts, idx, -1))
    run_end = np.minimum.accumulate(np.where(ends, idx, n)[::-1])[::-1]
    offset = idx - run_start
    zero = one & (offset % 2 == 1) & (offset <= run_end - run_start - 1)
    w[zero] = 0.0
    return w


def cumulative_distance(positions: FloatArray) -> FloatArray:
    """(N, 3) positions -> (N,) cumulative 3-D path length from the first sample (m)."""
    steps = np.sqrt(np.sum(np.diff(positions, axis=0) ** 2, axis=1))
    return np.concatenate([[0.0], np.cumsum(steps)])


def prf_histogram(distance_m: FloatArray, length_m: float, interval_m: float) -> tuple[FloatArray, IntArray]:
    """Eq. 6's bins: m = ceil(L/Δ) bins [iΔ, (i+1)Δ) (one bin when L = 0), d = mΔ in the last.

    Returns (edges (m + 1,), counts (m,)) for the distances (n,) in [0, L]. Raises
    PlaceRecognitionError when m would exceed MAX_PRF_BINS.
    """
    ratio = length_m / interval_m
    if not ratio <= MAX_PRF_BINS:  # also catches an infinite ratio from a subnormal Δ
        raise PlaceRecognitionError(
            f"option interval_m: a path of {length_m:g} m in s_PRF bins of {interval_m:g} m would need "
            f"{ratio:.3g} bins, more than {MAX_PRF_BINS:.0e}; choose a larger interval_m"
        )
    n_bins = max(1, math.ceil(ratio))
    edges = np.arange(n_bins + 1, dtype=np.float64) * interval_m
    index = np.minimum(np.floor(distance_m / interval_m).astype(np.intp), n_bins - 1)
    counts = np.bincount(index, minlength=n_bins).astype(np.int64)
    return edges, counts


def s_prf_from_counts(counts: IntArray) -> float:
    """std(bins) · m / n_binned (population std) = std / mean of the bin counts."""
    n_binned = int(counts.sum())
    return float(np.std(counts.astype(np.float64)) * counts.shape[0] / n_binned)


def _mahalanobis(delta: FloatArray, covariance: FloatArray) -> FloatArray:
    """sqrt(δ^T Σ^-1 δ) for (M, 3) δ and (M, 3, 3) symmetric positive definite Σ."""
    if delta.shape[0] == 0:
        return np.zeros(0, dtype=np.float64)
    x = np.linalg.solve(covariance, delta[:, :, None])[:, :, 0]
    return np.sqrt(np.maximum(np.einsum("mi,mi->m", delta, x), 0.0))


def evaluate_place_recognition(
    reference: Trajectory,
    localizations: Trajectory,
    options: PlaceRecOptions = PlaceRecOptions(),
    *,
    query_t_ns: IntArray | None = None,
    reference_is_ground_truth: bool = True,
) -> PlaceRecResult:
    """The metrics of DESIGN.md §4.8 for localizations `T_GC(t_k)` against `reference` `T_WC(t)`.

    `query_t_ns` are the session's 1 Hz query frame times for absolute recall (default:
    `select_query_frames(reference.t_ns)`, the reference's own samples subsampled to 1 Hz, which
    for the ground truth are image times); recall is computed only when
    `reference_is_ground_truth`. Raises PlaceRecognitionError for unusable input.
    """
    _check_trajectory(reference, "reference")
    _check_trajectory(localizations, "localizations")
    if len(reference) < 2:
        raise PlaceRecognitionError(f"reference: needs at least 2 poses, got {len(reference)}")

    ref_t = reference.t_ns
    ref_p, ref_R = pseudo_camera(reference)
    ref_q = tf_quaternion_from_matrix(ref_R)
    loc_t = localizations.t_ns
    loc_p, loc_R = pseudo_camera(localizations)
    n = loc_t.shape[0]

    # Step 1: the reference at the localization times.
    at = interpolate_se3(ref_t, ref_p, ref_q, loc_t, rotations=ref_R)
    valid = at.valid

    # Step 3: gravity check, c = (R_WCp(t_k) R_GCp,k^T)[2, 2] = row 2 of R_WCp . row 2 of R_GCp.
    weights = np.zeros(n, dtype=np.float64)
    gravity_failed = np.zeros(n, dtype=bool)
    passing = np.zeros(n, dtype=bool)
    if n >= 2:  # step 2: with fewer than 2 localizations nothing is checked
        vi = np.flatnonzero(valid)
        c = np.einsum("ij,ij->i", at.rotations[vi, 2, :], loc_R[vi, 2, :])
        ok = np.arccos(np.clip(c, -1.0, 1.0)) < math.radians(options.gravity_deg)
        gravity_failed[vi[~ok]] = True
        passing[vi[ok]] = True
    weights[gravity_failed] += 1.0

    # Step 4: the chain over consecutive passing localizations; the anchor always moves on.
    chain_idx = np.flatnonzero(passing)
    a, k = chain_idx[:-1], chain_idx[1:]
    T_W = se3_from_rt(at.rotations[chain_idx], at.positions[chain_idx])
    T_G = se3_from_rt(loc_R[chain_idx], loc_p[chain_idx])
    T_ref = se3_inverse(T_W[:-1]) @ T_W[1:]
    T_loc = se3_inverse(T_G[:-1]) @ T_G[1:]
    D = T_loc @ se3_inverse(T_ref)
    delta = np.empty((a.shape[0], 3), dtype=np.float64)
    delta[:, 0] = D[:, 0, 3]
    delta[:, 1] = D[:, 1, 3]
    delta[:, 2] = authors_yaw_of_matrix(D[:, :3, :3])

    # Step 6: Σ = Σ_odom(a -> k) + 2 diag(σ², σ², var_θ).
    steps = reference_steps(ref_p, ref_R, options.drift_model)
    covariance = interval_covariances(
        ref_t,
        ref_p,
        ref_R,
        steps,
        loc_t[a],
        at.positions[a],
        at.rotations[a],
        loc_t[k],
        at.positions[k],
        at.rotations[k],
        options.drift_model,
    )
    loc_cov = np.diag([options.loc_sigma_xy_m**2, options.loc_sigma_xy_m**2, options.loc_var_theta_rad2])
    covariance += 2.0 * loc_cov
    distance = _mahalanobis(delta, covariance)
    if options.mode == PlaceRecMode.PAPER:
        failed = distance > options.mahalanobis_gate
    else:
        failed = distance * distance > options.mahalanobis_gate
    np.add.at(weights, a[failed], 0.5)
    np.add.at(weights, k[failed], 0.5)
    failure_count = 2 * int(gravity_failed.sum()) + int(failed.sum())

    # Step 7: the sandwich rule over all localizations in input order.
    weights = sandwich_rule(weights)

    # Step 8: counts and normalisations.
    cumdist = cumulative_distance(ref_p)
    length_m = float(cumdist[-1])
    duration_s = float(ref_t[-1] - ref_t[0]) / NS_PER_S
    n_fp = failure_count / 2.0
    n_tp = n - n_fp
    true_positive = weights < 1.0

    # Step 9: s_PRF over the true positives inside the reference's time range.
    t_rel_s = (loc_t - ref_t[0]) * 1e-9
    distance_m = np.full(n, np.nan)
    distance_m[valid] = np.interp(t_rel_s[valid], (ref_t - ref_t[0]) * 1e-9, cumdist)
    binned = true_positive & valid
    edges, counts = prf_histogram(distance_m[binned], length_m, options.interval_m)
    s_prf: float | None
    if int(counts.sum()) == 0:
        s_prf = None
        s_prf_reason = (
            "no localizations"
            if n == 0
            else "no true-positive localization lies within the reference's time range"
        )
    else:
        s_prf, s_prf_reason = s_prf_from_counts(counts), None

    recall = None
    if reference_is_ground_truth:
        recall = absolute_recall(ref_t, loc_t, loc_p, loc_R, at, options, query_t_ns=query_t_ns)

    ref_xy = np.full((n, 2), np.nan)
    ref_xy[valid] = at.positions[valid, :2]
    figure = PlaceRecFigure(
        loc_xy_map=loc_p[:, :2].copy(),
        ref_xy_world=ref_xy,
        distance_m=distance_m,
        has_reference=valid.copy(),
        true_positive=true_positive,
        bin_edges_m=edges,
        bin_counts=counts,
    )
    chain = ChainTest(
        pairs=np.stack([a, k], axis=1) if a.size else np.zeros((0, 2), dtype=np.intp),
        delta=delta,
        covariance=covariance,
        distance=distance,
        failed=failed,
    )
    return PlaceRecResult(
        mode=options.mode,
        options=options,
        n_p=n,
        n_fp=n_fp,
        n_tp=n_tp,
        n_tp_per_m=n_tp / length_m if length_m > 0.0 else None,
        n_tp_per_s=n_tp / duration_s,
        s_prf=s_prf,
        s_prf_reason=s_prf_reason,
        length_m=length_m,
        duration_s=duration_s,
        weights=weights,
        gravity_failed=gravity_failed,
        chain=chain,
        recall=recall,
        figure=figure,
        failure_count=failure_count,
    )


def pool_place_recognition(results: Sequence[PlaceRecResult]) -> dict[str, Any]:
    """Aggregate over session pairs: sums of counts, lengths and durations; pooled N_tp/L and
    N_tp/t_n (ratios of sums); mean s_PRF over the pairs where it is defined; recall pooled over
    all query frames (the sum of localized queries over the sum of queries).
    """
    if not results:
        raise PlaceRecognitionError("nothing to pool: no place-recognition results")
    n_p = sum(r.n_p for r in results)
    n_fp = sum(r.n_fp for r in results)
    n_tp = sum(r.n_tp for r in results)
    length_m = sum(r.length_m for r in results)
    duration_s = sum(r.duration_s for r in results)
    s_prfs = [r.s_prf for r in results if r.s_prf is not None]
    recalls = [r.recall for r in results if r.recall is not None]
    recall: dict[str, Any] | None = None
    if recalls and len(recalls) == len(results):
        thresholds = recalls[0].thresholds
        queries = sum(rc.queries for rc in recalls)
        localized = [sum(rc.localized[i] for rc in recalls) for i in range(len(thresholds))]
        recall = {
            "thresholds": [list(t) for t in thresholds],
            "percent": [100.0 * x / queries if queries else 0.0 for x in localized],
            "queries": queries,
        }
    return {
        "mode": str(results[0].mode),
        "sessions": len(results),
        "n_p": n_p,
        "n_fp": n_fp,
        "n_tp": n_tp,
        "n_tp_per_m": n_tp / length_m if length_m > 0 else None,
        "n_tp_per_s": n_tp / duration_s if duration_s > 0 else None,
        "s_prf_mean": float(np.mean(s_prfs)) if s_prfs else None,
        "length_m": length_m,
        "duration_s": duration_s,
        "recall": recall,
    }
