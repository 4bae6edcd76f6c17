"""SE(3) interpolation of a timed reference trajectory at query times, vectorised.

The rule is the one ROS tf applies to a buffer of stamped transforms (DESIGN.md §4.8 step 1):
- a query time equal to a sample stamp returns that sample itself (bit for bit);
- a query strictly between two samples gets the linear interpolation of the positions and the
  shortest-path spherical linear interpolation (slerp) of the rotations, with the ratio
  `r = (t - t_i) / (t_{i+1} - t_i)` computed from the exact int64 nanoseconds;
- a query outside `[t_first, t_last]` has no pose (`valid` is False, arrays hold NaN there).

Shapes: N reference samples, M queries. Quaternions are Hamilton, scalar last (x, y, z, w).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.scoring.geometry import quat_to_matrix
from app.scoring.types import BoolArray, FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class InterpolatedPoses:
    """Reference poses at M query times.

    - `valid`     (M,) bool: the query lies within the reference time range (inclusive)
    - `exact`     (M,) bool: the query equals a sample stamp (then the sample is returned as is)
    - `index`     (M,) intp: i with `t_i <= t < t_{i+1}` (or the last sample for t == t_last);
                  -1 where not valid
    - `positions` (M, 3) float64 metres; NaN where not valid
    - `quat_xyzw` (M, 4) float64 unit quaternions; NaN where not valid
    - `rotations` (M, 3, 3) float64; NaN where not valid
    """

    valid: BoolArray
    exact: BoolArray
    index: NDArray[np.intp]
    positions: FloatArray
    quat_xyzw: FloatArray
    rotations: FloatArray


def slerp_shortest(q0: FloatArray, q1: FloatArray, ratio: FloatArray) -> FloatArray:
    """Shortest-path slerp between (M, 4) unit quaternions at (M,) ratios in [0, 1] -> (M, 4).

    `q1` is negated where `q0 . q1 < 0`, so the result follows the shorter arc, as tf's slerp does.
    The angle between the 4-vectors is taken as `2 atan2(|q0 - q1|, |q0 + q1|)`, which stays
    accurate for nearly equal quaternions (unlike `acos(q0 . q1)`); when it is exactly zero the
    weights fall back to `(1 - r, r)`. The result is renormalised.
    """
    dot = np.einsum("ij,ij->i", q0, q1)
    q1s = np.where((dot < 0.0)[:, None], -q1, q1)
    phi = 2.0 * np.arctan2(np.linalg.norm(q0 - q1s, axis=1), np.linalg.norm(q0 + q1s, axis=1))
    sin_phi = np.sin(phi)
    nonzero = sin_phi > 0.0
    safe = np.where(nonzero, sin_phi, 1.0)
    w0 = np.where(nonzero, np.sin((1.0 - ratio) * phi) / safe, 1.0 - ratio)
    w1 = np.where(nonzero, np.sin(ratio * phi) / safe, ratio)
    out = w0[:, None] * q0 + w1[:, None] * q1s
    return np.asarray(out / np.linalg.norm(out, axis=1, keepdims=True), dtype=np.float64)


def interpolate_se3(
    t_ns: IntArray,
    positions: FloatArray,
    quat_xyzw: FloatArray,
    query_t_ns: IntArray,
    rotations: FloatArray | None = None,
) -> InterpolatedPoses:
    """Reference poses at `query_t_ns` (M,) from samples `t_ns` (N,) strictly increasing,
    `positions` (N, 3) and `quat_xyzw` (N, 4) unit quaternions.

    `rotations` (N, 3, 3), when the caller already holds the samples' matrices, is used for the
    exact-stamp queries so that they return the sample's matrix bit for bit; otherwise the
    matrices are computed from `quat_xyzw`.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    q = np.asarray(query_t_ns, dtype=np.int64)
    n, m = t.shape[0], q.shape[0]
    positions_out = np.full((m, 3), np.nan)
    quat_out = np.full((m, 4), np.nan)
    rot_out = np.full((m, 3, 3), np.nan)
    index = np.full(m, -1, dtype=np.intp)
    if n == 0 or m == 0:
        empty = np.zeros(m, dtype=bool)
        return InterpolatedPoses(empty, empty.copy(), index, positions_out, quat_out, rot_out)

    valid = (q >= t[0]) & (q <= t[-1])
    lower = np.searchsorted(t, q, side="right") - 1  # t[lower] <= q < t[lower + 1]
    index[valid] = lower[valid]
    exact = np.zeros(m, dtype=bool)
    exact[valid] = t[lower[valid]] == q[valid]

    ex = np.flatnonzero(exact)
    ie = lower[ex]
    positions_out[ex] = positions[ie]
    quat_out[ex] = quat_xyzw[ie]
    rot_out[ex] = rotations[ie] if rotations is not None else quat_to_matrix(quat_xyzw[ie])

    mid = np.flatnonzero(valid & ~exact)
    if mid.size:
        i0 = lower[mid]
        i1 = i0 + 1
        # Exact integer differences first; the ratio is then a single float division.
        ratio = (q[mid] - t[i0]).astype(np.float64) / (t[i1] - t[i0]).astype(np.float64)
        p0, p1 = positions[i0], positions[i1]
        positions_out[mid] = p0 + (p1 - p0) * ratio[:, None]
        qi = slerp_shortest(quat_xyzw[i0], quat_xyzw[i1], ratio)
        quat_out[mid] = qi
        rot_out[mid] = quat_to_matrix(qi)
    return InterpolatedPoses(valid, exact, index, positions_out, quat_out, rot_out)
