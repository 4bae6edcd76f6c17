"""Error statistics, ATE, RPE pairing and errors, KITTI drift (DESIGN.md §4.4–4.7).

Inputs are matched, aligned arrays in component-major layout (column k of the reference goes with
column k of the estimate): positions (3, N) metres, orientations (4, N) unit quaternions with rows
x, y, z, w, times (N,) int64 ns. Component-major rows are contiguous, which makes the batched
quaternion products several times faster than on (N, 4) rows.
Relative errors follow Sturm et al. / evo: `E_ij = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)`, Q the reference and
P the estimate; they are composed as quaternions (cheaper than 4x4 matrices, same result to
rounding), and ‖trans(E_ij)‖ = ‖trans(P_i⁻¹ P_j) − trans(Q_i⁻¹ Q_j)‖ because rotations keep lengths.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.scoring.errors import MetricError
from app.scoring.geometry import cm_relative_angle_rad
from app.scoring.options import MAX_RPE_DELTA, RpePairs, RpeUnit
from app.scoring.types import FloatArray, IndexArray, IntArray

RPE_RELATIVE_TOLERANCE = 0.1
"""`all` pairs in s or m: the separation must be within this fraction of Δ (evo's `rel_delta_tol`)."""

DRIFT_STEP_FRAMES = 10
"""Drift segments start every this many matched frames (KITTI devkit `step_size`)."""


def _readonly(*arrays: NDArray[np.generic]) -> None:
    """Results are immutable values: their arrays are made read-only (a flag, not a copy)."""
    for array in arrays:
        array.setflags(write=False)


# ---------------------------------------------------------------------------------------------
# Statistics


@dataclass(frozen=True)
class Stats:
    """Summary of N >= 1 non-negative errors; `std` is the population standard deviation."""

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    n: int

    @classmethod
    def of(cls, errors: FloatArray, what: str = "errors") -> Stats:
        e = np.asarray(errors, dtype=np.float64)
        if e.size == 0:
            raise MetricError(f"no {what} to summarise")
        return cls(
            rmse=math.sqrt(float(np.mean(e * e))),
            mean=float(np.mean(e)),
            median=float(np.median(e)),
            std=float(np.std(e)),
            min=float(np.min(e)),
            max=float(np.max(e)),
            n=int(e.size),
        )

    def to_dict(self) -> dict[str, float | int]:
        return {
            "rmse": self.rmse,
            "mean": self.mean,
            "median": self.median,
            "std": self.std,
            "min": self.min,
            "max": self.max,
            "n": self.n,
        }


# ---------------------------------------------------------------------------------------------
# Paths


def accumulated_distances(positions: FloatArray) -> FloatArray:
    """(3, N) -> (N,) path length from the first position, metres (evo's `accumulated_distances`)."""
    if positions.shape[1] == 0:
        return np.zeros(0)
    d = np.diff(positions, axis=1)
    steps = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    return np.concatenate(([0.0], np.cumsum(steps)))


def path_length_m(positions: FloatArray) -> float:
    d = accumulated_distances(positions)
    return float(d[-1]) if d.size else 0.0


# ---------------------------------------------------------------------------------------------
# ATE


def ate_errors(
    ref_positions: FloatArray, ref_quat: FloatArray, est_positions: FloatArray, est_quat: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Per-pose ATE on aligned poses: translation ‖p_ref − p_est‖ (m), rotation angle(R_refᵀ R_est) (deg)."""
    d = ref_positions - est_positions
    trans = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    rot = np.degrees(cm_relative_angle_rad(ref_quat, est_quat))
    return trans, rot


# ---------------------------------------------------------------------------------------------
# RPE pairs


def _closest_after(values: NDArray[np.float64] | IntArray, delta: float | int) -> IndexArray:
    """For every i < N-1: the j > i minimising |(values[j] − values[i]) − delta|, first on ties.

    `values` is non-decreasing (path length or time). evo computes this with an O(N²) argmin; the
    minimum sits where the separation crosses Δ, so only the neighbours of `searchsorted` are
    tried, each mapped to the first index of its (possibly repeated) value, and compared with evo's
    own arithmetic.
    """
    n = values.shape[0]
    i = np.arange(n - 1, dtype=np.intp)
    vi = values[:-1]
    k = np.searchsorted(values, vi + delta, side="left")
    best = np.full(n - 1, -1, dtype=np.intp)
    best_err: NDArray[np.float64] | IntArray = np.zeros(0)
    for shift in (-2, -1, 0, 1):
        c = np.clip(k + shift, i + 1, n - 1)
        first = np.maximum(i + 1, np.searchsorted(values, values[c], side="left"))
        err = np.abs((values[first] - vi) - delta)
        if shift == -2:
            best, best_err = first, err
        else:
            better = (err < best_err) | ((err == best_err) & (first < best))
            best = np.where(better, first, best)
            best_err = np.where(better, err, best_err)
    return best.astype(np.intp)


def _chain(values: NDArray[np.float64] | IntArray, delta: float | int) -> IndexArray:
    """evo's consecutive ids: start at 0; the next id is the first index whose separation from the
    current id reaches Δ (>=). Returns the ids; pairs are consecutive ids.

    The successor of every index is found at once (`searchsorted`); only the walk along the chain
    is sequential, one list step per pair. For path length evo sums the steps since the current id
    afresh, here cumulative sums are differenced: the two can disagree only when a separation
    equals Δ to within rounding (~1e-15 relative); for time (int64 ns) the test is exact."""
    n = values.shape[0]
    nxt = np.searchsorted(values, values + delta, side="left")
    # searchsorted compares values[j] >= values[i] + Δ, the definition is values[j] - values[i] >= Δ:
    # they differ only by a rounding step, so step forward while the exact test fails.
    nxt = np.maximum(nxt, np.arange(1, n + 1))
    for _ in range(4):
        inside = nxt < n
        j = np.where(inside, nxt, n - 1)
        fail = inside & ((values[j] - values) < delta)
        if not fail.any():
            break
        nxt = np.where(fail, nxt + 1, nxt)
    nxt_list = nxt.tolist()
    ids = []
    p = 0
    while p < n:
        ids.append(p)
        p = nxt_list[p]
    return np.asarray(ids, dtype=np.intp)


def _check_delta(delta: float, unit: RpeUnit) -> None:
    """Δ must be representable: in (0, MAX_RPE_DELTA], whole frames, at least 1 ns (int64 ns times
    would otherwise overflow or round Δ to 0)."""
    if not (0.0 < delta <= MAX_RPE_DELTA):  # False for NaN
        raise MetricError(f"RPE: Δ must be in (0, {MAX_RPE_DELTA:g}] {unit.value}, got {delta!r}")
    if unit is RpeUnit.FRAMES and delta != int(delta):
        raise MetricError(f"RPE: Δ must be a whole number of frames, got {delta!r}")
    if unit is RpeUnit.SECONDS and round(delta * 1e9) < 1:
        raise MetricError(f"RPE: Δ = {delta!r} s is below 1 ns, the resolution of timestamps")


def rpe_pairs(
    t_ns: IntArray,
    positions: FloatArray,
    delta: float,
    unit: RpeUnit | str,
    pairs: RpePairs | str,
) -> tuple[IndexArray, IndexArray]:
    """Index pairs (i, j), i < j, into the matched poses, separations measured on the given
    times / positions (reference or estimate). Frames: j = i + Δ; s and m: see DESIGN.md §4.5."""
    unit, pairs = RpeUnit(unit), RpePairs(pairs)
    _check_delta(delta, unit)
    n = t_ns.shape[0]  # positions: (3, N)
    empty = np.zeros(0, dtype=np.intp)
    if n < 2:
        return empty, empty
    if unit is RpeUnit.FRAMES:
        d = int(delta)
        if pairs is RpePairs.ALL:
            i = np.arange(max(n - d, 0), dtype=np.intp)
            return i, i + d
        ids = np.arange(0, n, d, dtype=np.intp)
        return ids[:-1], ids[1:]
    if unit is RpeUnit.METRES:
        values: NDArray[np.float64] | IntArray = accumulated_distances(positions)
        step: float | int = float(delta)
        if pairs is RpePairs.ALL:
            j = _closest_after(values, step)
            i = np.arange(n - 1, dtype=np.intp)
            ok = np.abs((values[j] - values[i]) - step) <= step * RPE_RELATIVE_TOLERANCE
            return i[ok], j[ok]
    else:
        values = t_ns - t_ns[0]
        step = round(delta * 1e9)
        if pairs is RpePairs.ALL:
            j = _closest_after(values, step)
            i = np.arange(n - 1, dtype=np.intp)
            # exact in integers: |sep − Δ| <= Δ / 10
            ok = np.abs((values[j] - values[i]) - step) * 10 <= step
            return i[ok], j[ok]
    ids = _chain(values, step)
    return ids[:-1], ids[1:]


# ---------------------------------------------------------------------------------------------
# Relative errors (RPE and drift share them)


def relative_errors(
    i: IndexArray,
    j: IndexArray,
    ref_positions: FloatArray,
    ref_quat: FloatArray,
    est_positions: FloatArray,
    est_quat: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """‖trans(E_ij)‖ (m) and angle(E_ij) (deg) for each pair, E_ij = (Q_i⁻¹Q_j)⁻¹(P_i⁻¹P_j)."""
    t_ref, q_ref = _relative_motion(ref_positions, ref_quat, i, j)
    t_est, q_est = _relative_motion(est_positions, est_quat, i, j)
    dx, dy, dz = t_est[0] - t_ref[0], t_est[1] - t_ref[1], t_est[2] - t_ref[2]
    trans = np.sqrt(dx * dx + dy * dy + dz * dz)
    rot = np.degrees(cm_relative_angle_rad(q_ref, q_est))
    return trans, rot


Components = tuple[FloatArray, ...]


def _as_slice(index: IndexArray) -> IndexArray | slice:
    """An evenly spaced index array as the equivalent slice (a view instead of a gathered copy):
    frame pairs (i, i + Δ) and consecutive chains are, and they are the common case."""
    if index.size < 2:
        return index
    step = int(index[1] - index[0])
    if step <= 0 or not bool(np.all(np.diff(index) == step)):
        return index
    return slice(int(index[0]), int(index[-1]) + 1, step)


def _relative_motion(
    positions: FloatArray, quat: FloatArray, i: IndexArray, j: IndexArray
) -> tuple[Components, Components]:
    """T_i⁻¹ T_j for (3, N) / (4, N) poses at index pairs: translation R_iᵀ(p_j − p_i) and rotation
    q_i⁻¹ ⊗ q_j, as tuples of (K,) component arrays (no stacking: fewer copies over 10^6 pairs)."""
    si, sj = _as_slice(i), _as_slice(j)
    ax, ay, az, aw = quat[:, si]
    bx, by, bz, bw = quat[:, sj]
    vx, vy, vz = positions[:, sj] - positions[:, si]
    # rotate v by q_i⁻¹ = (−a_v, a_w): v + 2 a_w (u × v) + 2 u × (u × v), u = −a_v
    cx = 2.0 * (az * vy - ay * vz)
    cy = 2.0 * (ax * vz - az * vx)
    cz = 2.0 * (ay * vx - ax * vy)
    tx = vx + aw * cx - (ay * cz - az * cy)
    ty = vy + aw * cy - (az * cx - ax * cz)
    tz = vz + aw * cz - (ax * cy - ay * cx)
    qx = aw * bx - ax * bw - ay * bz + az * by
    qy = aw * by - ay * bw - az * bx + ax * bz
    qz = aw * bz - az * bw - ax * by + ay * bx
    qw = aw * bw + ax * bx + ay * by + az * bz
    return (tx, ty, tz), (qx, qy, qz, qw)


@dataclass(frozen=True, eq=False)
class RpeResult:
    """RPE over K pairs: index arrays (K,), errors (K,) in m and deg, and their statistics."""

    delta: float
    unit: RpeUnit
    pairs: RpePairs
    i: IndexArray
    j: IndexArray
    trans_errors: FloatArray
    rot_errors_deg: FloatArray
    trans: Stats
    rot_deg: Stats

    def __post_init__(self) -> None:
        _readonly(self.i, self.j, self.trans_errors, self.rot_errors_deg)

    def to_dict(self) -> dict[str, object]:
        return {
            "delta": float(self.delta),
            "unit": self.unit.value,
            "trans": self.trans.to_dict(),
            "rot_deg": self.rot_deg.to_dict(),
        }


def rpe(
    i: IndexArray,
    j: IndexArray,
    ref_positions: FloatArray,
    ref_quat: FloatArray,
    est_positions: FloatArray,
    est_quat: FloatArray,
    *,
    delta: float,
    unit: RpeUnit,
    pairs: RpePairs,
    span: float | None = None,
) -> RpeResult:
    """RPE over the pairs (i, j) of matched poses. `span`: the largest separation among the poses
    in Δ's unit (time, path length or frames, on the trajectory the pairs were measured on); it
    only makes the error message for "no pair" say whether Δ is too long or too short."""
    if i.size == 0:
        raise MetricError(_no_pair_message(delta, unit, pairs, span))
    trans, rot = relative_errors(i, j, ref_positions, ref_quat, est_positions, est_quat)
    return RpeResult(
        delta, unit, pairs, i, j, trans, rot, Stats.of(trans, "RPE pairs"), Stats.of(rot, "RPE pairs")
    )


def _no_pair_message(delta: float, unit: RpeUnit, pairs: RpePairs, span: float | None) -> str:
    head = f"RPE: no pose pair {delta:g} {unit.value} apart among the matched poses (pairing {pairs.value})"
    if span is None:
        return f"{head}; choose another --rpe-delta"
    if delta > span:
        return f"{head}: they span only {span:g} {unit.value}; choose a smaller --rpe-delta"
    tolerance = "" if unit is RpeUnit.FRAMES else f" within {RPE_RELATIVE_TOLERANCE:.0%}"
    return (
        f"{head}: Δ is shorter than the spacing of the poses (no separation{tolerance} of Δ); "
        "choose a larger --rpe-delta"
    )


def separation_span(t_ns: IntArray, positions: FloatArray, unit: RpeUnit | str) -> float:
    """Largest separation among (N,) times / (3, N) positions in the unit of Δ: s, m of path length
    or frames (N − 1); 0 for fewer than two poses."""
    unit = RpeUnit(unit)
    n = t_ns.shape[0]
    if n < 2:
        return 0.0
    if unit is RpeUnit.FRAMES:
        return float(n - 1)
    if unit is RpeUnit.METRES:
        return path_length_m(positions)
    return int(t_ns[-1] - t_ns[0]) / 1e9


# ---------------------------------------------------------------------------------------------
# Drift (KITTI devkit)


@dataclass(frozen=True)
class DriftLength:
    """Drift over segments of one length; errors are None when no segment of that length exists."""

    length_m: float
    segments: int
    t_err_pct: float | None
    r_err_deg_per_m: float | None

    def to_dict(self) -> dict[str, object]:
        return {
            "length_m": self.length_m,
            "segments": self.segments,
            "t_err_pct": self.t_err_pct,
            "r_err_deg_per_m": self.r_err_deg_per_m,
        }


@dataclass(frozen=True, eq=False)
class DriftResult:
    """Per-length drift and the raw segments (for pooling across sequences).

    Segment arrays (S,): `segment_length_m` (the nominal L), `segment_start` index of the first
    matched pose, `segment_t_err` ‖trans(E)‖ / L (ratio), `segment_r_err` angle(E) / L (deg/m).
    """

    lengths_m: tuple[float, ...]
    per_length: tuple[DriftLength, ...]
    segment_length_m: FloatArray
    segment_start: IndexArray
    segment_t_err: FloatArray
    segment_r_err: FloatArray

    def __post_init__(self) -> None:
        _readonly(self.segment_length_m, self.segment_start, self.segment_t_err, self.segment_r_err)

    @property
    def t_err_pct(self) -> float | None:
        return _mean_or_none(self.segment_t_err, 100.0)

    @property
    def r_err_deg_per_m(self) -> float | None:
        return _mean_or_none(self.segment_r_err, 1.0)

    def to_dict(self) -> dict[str, object]:
        return {
            "lengths_m": list(self.lengths_m),
            "t_err_pct": self.t_err_pct,
            "r_err_deg_per_m": self.r_err_deg_per_m,
            "per_length": [entry.to_dict() for entry in self.per_length],
        }


def _mean_or_none(values: FloatArray, factor: float) -> float | None:
    return float(np.mean(values) * factor) if values.size else None


def drift_from_segments(
    lengths_m: tuple[float, ...],
    segment_length_m: FloatArray,
    t_err: FloatArray,
    r_err: FloatArray,
    segment_start: IndexArray | None = None,
) -> DriftResult:
    """Per-length summary of the given segments (KITTI: the mean over segments of each length)."""
    per_length = []
    for length in lengths_m:
        mask = segment_length_m == length
        per_length.append(
            DriftLength(
                length_m=float(length),
                segments=int(mask.sum()),
                t_err_pct=_mean_or_none(t_err[mask], 100.0),
                r_err_deg_per_m=_mean_or_none(r_err[mask], 1.0),
            )
        )
    start = segment_start if segment_start is not None else np.zeros(t_err.shape[0], dtype=np.intp)
    return DriftResult(tuple(lengths_m), tuple(per_length), segment_length_m, start, t_err, r_err)


def drift(
    lengths_m: tuple[float, ...],
    ref_positions: FloatArray,
    ref_quat: FloatArray,
    est_positions: FloatArray,
    est_quat: FloatArray,
    distance_m: FloatArray | None = None,
) -> DriftResult:
    """KITTI drift: segments start every 10 matched frames; for length L the segment ends at the
    first matched pose whose reference path distance exceeds start + L (strictly).

    `distance_m` (N,): the reference path distance, when already computed."""
    dist = accumulated_distances(ref_positions) if distance_m is None else distance_m
    n = dist.shape[0]
    starts = np.arange(0, n, DRIFT_STEP_FRAMES, dtype=np.intp)
    seg_i, seg_j, seg_len = [], [], []
    for length in lengths_m:
        ends = np.searchsorted(dist, dist[starts] + length, side="right")
        ok = ends < n
        seg_i.append(starts[ok])
        seg_j.append(ends[ok].astype(np.intp))
        seg_len.append(np.full(int(ok.sum()), float(length)))
    i = np.concatenate(seg_i)
    j = np.concatenate(seg_j)
    lengths = np.concatenate(seg_len)
    trans, rot = relative_errors(i, j, ref_positions, ref_quat, est_positions, est_quat)
    return drift_from_segments(lengths_m, lengths, trans / lengths, rot / lengths, i)
