"""Absolute recall of a place recognizer against the ground truth (DESIGN.md §4.8, beyond the paper).

The map frame G of the localizations and the ground-truth world W differ by an unknown rigid
transform `T_WG`. It is estimated robustly from all localizations, each of which proposes
`T_WC(t_k) T_GC,k^-1`:

1. heading consensus: the yaw of every proposal; the densest window of width 2 `recall_gate_deg`
   on the circle wins and its circular mean is the heading (robust to any fraction of outliers
   as long as the good ones agree);
2. translation consensus: with that heading, every proposal's translation; the one with most
   neighbours within `recall_gate_m` wins, and the mean of its neighbours is the translation;
3. refinement on inliers (residual within `recall_gate_m` and `recall_gate_deg` at the
   localization itself), repeated until the inlier set is stable: the full SE(3) least squares
   `min sum |R p_G,i + t - p_W,i|^2 / sigma_xy^2 + |R R_G,i - R_W,i|_F^2 / (2 sigma_theta^2)`,
   solved in closed form (weighted Umeyama with rotation terms, SVD with the reflection fix), so
   collinear localizations along one corridor stay well posed.

A transform fitted to one or two localizations would grade them against themselves (a single
localization 50 m off agrees perfectly with the T_WG it proposes), so the estimate needs a minimum
consensus: at least `recall_min_inliers` (default 3) localizations in its final inlier set. Below
it, T_WG is not estimated and every query frame counts as not localized (0 %), with the reason.

Then each query frame (1 Hz) is answered by the localization nearest in time within
`query_tolerance_s` (the localization of that image frame); the query counts as localized within
(τ m, α deg) when `|T_WG T_GC,k - T_WC(t_k)|` has position error <= τ and rotation angle <= α.
A query without an answer counts as not localized: silence counts against the method. Queries
outside the ground truth's time range cannot be judged and are left out of the denominator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.scoring.errors import PlaceRecognitionError
from app.scoring.geometry import rot_z, rotation_angle_deg
from app.scoring.interpolation import InterpolatedPoses
from app.scoring.options import PlaceRecOptions
from app.scoring.types import BoolArray, FloatArray, IntArray

MAX_REFINEMENTS = 20
MAX_HYPOTHESES = 256


@dataclass(frozen=True, eq=False)
class AbsoluteRecall:
    """Recall of the 1 Hz query frames.

    - `thresholds` ((metres, degrees), ...); `percent` and `localized` per threshold
    - `queries` query frames inside the ground truth's range; `answered` those with a localization
    - `T_WG` (4, 4) the estimated map-to-world transform; None when it could not be estimated
      (no localization in the ground truth's range, or fewer inliers than the minimum consensus)
    - `inliers` localizations in the final inlier set of the consensus
    - `reason` why T_WG was not estimated (None when it was)
    """

    thresholds: tuple[tuple[float, float], ...]
    percent: tuple[float, ...]
    localized: tuple[int, ...]
    queries: int
    answered: int
    T_WG: FloatArray | None
    inliers: int
    reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "thresholds": [[float(m), float(d)] for m, d in self.thresholds],
            "percent": [float(p) for p in self.percent],
            "queries": self.queries,
        }


def default_query_times(t_first_ns: int, t_last_ns: int, rate_hz: float = 1.0) -> IntArray:
    """A grid `t_first + j / rate` (ns) up to and including `t_last`."""
    period = round(1e9 / rate_hz)
    count = (t_last_ns - t_first_ns) // period + 1
    return (t_first_ns + period * np.arange(count, dtype=np.int64)).astype(np.int64)


def select_query_frames(frame_t_ns: IntArray, rate_hz: float = 1.0) -> IntArray:
    """Subsample a session's image timestamps (N,) increasing to about `rate_hz`: for each grid
    time `t_0 + j / rate` the nearest frame, without repeats -> (Q,) int64 ns."""
    t = np.asarray(frame_t_ns, dtype=np.int64)
    if t.shape[0] == 0:
        return t.copy()
    grid = default_query_times(int(t[0]), int(t[-1]), rate_hz)
    right = np.clip(np.searchsorted(t, grid), 1, t.shape[0] - 1) if t.shape[0] > 1 else None
    if right is None:
        return t.copy()
    left = right - 1
    nearest = np.where(np.abs(t[right] - grid) < np.abs(grid - t[left]), right, left)
    return np.asarray(t[np.unique(nearest)], dtype=np.int64)


def _circular_consensus(yaw: FloatArray, half_window_rad: float) -> BoolArray:
    """Members of the densest arc of width 2 `half_window_rad` among angles (n,) in (-pi, pi]."""
    n = yaw.shape[0]
    if 2.0 * half_window_rad >= 2.0 * math.pi:
        return np.ones(n, dtype=bool)
    order = np.argsort(yaw, kind="stable")
    ys = yaw[order]
    doubled = np.concatenate([ys, ys + 2.0 * math.pi])
    end = np.searchsorted(doubled, ys + 2.0 * half_window_rad, side="right")
    counts = np.minimum(end - np.arange(n), n)
    best = int(np.argmax(counts))
    members = np.zeros(n, dtype=bool)
    members[order[(best + np.arange(counts[best])) % n]] = True
    return members


def _fit_se3(
    p_G: FloatArray, R_G: FloatArray, p_W: FloatArray, R_W: FloatArray, sigma_xy: float, sigma_theta: float
) -> tuple[FloatArray, FloatArray]:
    """Least-squares (R, t) with `T_WG p_G ~ p_W` and `R R_G ~ R_W` for n >= 1 pairs."""
    cg, cw = p_G.mean(axis=0), p_W.mean(axis=0)
    M = (p_W - cw).T @ (p_G - cg) / sigma_xy**2
    M = M + np.einsum("nij,nkj->ik", R_W, R_G) / (2.0 * sigma_theta**2)
    U, _, Vt = np.linalg.svd(M)
    fix = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt)) or 1.0)])
    R = U @ fix @ Vt
    return R, cw - R @ cg


def _residuals(
    R: FloatArray, t: FloatArray, p_G: FloatArray, R_G: FloatArray, p_W: FloatArray, R_W: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Position error (m) and rotation angle (deg) of `T_WG T_GC,i` against `T_WC,i`, each (n,)."""
    pos = np.linalg.norm(p_G @ R.T + t - p_W, axis=1)
    rot = rotation_angle_deg(np.swapaxes(R_W, 1, 2) @ (R @ R_G))
    return pos, rot


def estimate_T_WG(
    p_G: FloatArray,
    R_G: FloatArray,
    p_W: FloatArray,
    R_W: FloatArray,
    gate_m: float,
    gate_deg: float,
    sigma_xy: float,
    sigma_theta: float,
) -> tuple[FloatArray, BoolArray]:
    """Robust `T_WG` (4, 4) from n >= 1 localizations `T_GC,i` (p_G (n, 3), R_G (n, 3, 3)) and the
    reference at their times `T_WC,i` (p_W, R_W); returns it with the (n,) inlier mask."""
    X_R = R_W @ np.swapaxes(R_G, 1, 2)
    yaw = np.arctan2(X_R[:, 1, 0], X_R[:, 0, 0])
    members = np.flatnonzero(_circular_consensus(yaw, math.radians(gate_deg)))
    heading = math.atan2(float(np.sin(yaw[members]).sum()), float(np.cos(yaw[members]).sum()))
    R = rot_z(np.array([heading]))[0]
    t_cand = p_W[members] - p_G[members] @ R.T
    # Hypotheses: every candidate, or an even subsample of MAX_HYPOTHESES of them.
    hyp = np.unique(np.linspace(0, t_cand.shape[0] - 1, min(t_cand.shape[0], MAX_HYPOTHESES)).astype(np.intp))
    # Squared distances hypothesis x candidate by |a|^2 + |b|^2 - 2 a.b on centred translations
    # (metre-scale after centring, so the expansion loses nothing at a metre gate).
    centred = t_cand - t_cand.mean(axis=0)
    sq = np.sum(centred * centred, axis=1)
    d2 = sq[hyp, None] + sq[None, :] - 2.0 * (centred[hyp] @ centred.T)
    support = np.count_nonzero(d2 <= gate_m * gate_m, axis=1)
    best = int(hyp[int(np.argmax(support))])
    close = np.linalg.norm(t_cand - t_cand[best], axis=1) <= gate_m
    t = t_cand[close].mean(axis=0)

    inliers = np.zeros(p_G.shape[0], dtype=bool)
    for _ in range(MAX_REFINEMENTS):
        pos, rot = _residuals(R, t, p_G, R_G, p_W, R_W)
        current = (pos <= gate_m) & (rot <= gate_deg)
        if not current.any() or np.array_equal(current, inliers):
            break
        inliers = current
        R, t = _fit_se3(p_G[inliers], R_G[inliers], p_W[inliers], R_W[inliers], sigma_xy, sigma_theta)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T, inliers


def absolute_recall(
    ref_t: IntArray,
    loc_t: IntArray,
    loc_p: FloatArray,
    loc_R: FloatArray,
    at: InterpolatedPoses,
    options: PlaceRecOptions,
    *,
    query_t_ns: IntArray | None = None,
) -> AbsoluteRecall:
    """Recall of the query frames; poses may be camera or pseudo-camera (errors are the same).

    `ref_t` the ground truth's stamps, `loc_*` the localizations (n,), `at` the ground truth at
    the localization times. `query_t_ns` default: `select_query_frames(ref_t)`, the ground truth's
    own samples subsampled to 1 Hz (its stamps are the session's image times). Raises
    PlaceRecognitionError when no query time lies in the reference's range.
    """
    thresholds = tuple((float(m), float(d)) for m, d in options.recall_thresholds)
    if query_t_ns is None:
        # The reference's own samples, subsampled to 1 Hz: for the ground truth these are image
        # times, so localizations of image frames answer them whatever the phase of the 1 Hz grid.
        queries = select_query_frames(ref_t)
    else:
        queries = np.asarray(query_t_ns, dtype=np.int64)
        n_given = queries.shape[0]
        queries = queries[(queries >= ref_t[0]) & (queries <= ref_t[-1])]
        if queries.shape[0] == 0:
            raise PlaceRecognitionError(
                f"query times: none of the {n_given} query times lies within the reference's time range"
            )
    n_queries = int(queries.shape[0])

    # Each query is answered by the nearest localization in time, within the tolerance.
    tol_ns = round(options.query_tolerance_s * 1e9)
    answered = np.zeros(n_queries, dtype=bool)
    nearest = np.zeros(n_queries, dtype=np.intp)
    if loc_t.shape[0]:
        right = np.searchsorted(loc_t, queries)
        left = np.clip(right - 1, 0, loc_t.shape[0] - 1)
        right = np.clip(right, 0, loc_t.shape[0] - 1)
        nearest = np.where(np.abs(loc_t[right] - queries) < np.abs(queries - loc_t[left]), right, left)
        answered = (np.abs(loc_t[nearest] - queries) <= tol_ns) & at.valid[nearest]
    n_answered = int(np.count_nonzero(answered))

    def not_estimated(inliers: int, reason: str) -> AbsoluteRecall:
        zero = tuple(0 for _ in thresholds)
        return AbsoluteRecall(
            thresholds, tuple(0.0 for _ in thresholds), zero, n_queries, n_answered, None, inliers, reason
        )

    usable = np.flatnonzero(at.valid)
    if usable.size == 0:
        return not_estimated(0, "no localization lies within the ground truth's time range")

    sigma_theta = math.sqrt(options.loc_var_theta_rad2)
    T_WG, inlier_mask = estimate_T_WG(
        loc_p[usable],
        loc_R[usable],
        at.positions[usable],
        at.rotations[usable],
        options.recall_gate_m,
        options.recall_gate_deg,
        options.loc_sigma_xy_m,
        sigma_theta,
    )
    n_inliers = int(inlier_mask.sum())
    if n_inliers < options.recall_min_inliers:
        return not_estimated(
            n_inliers,
            f"only {n_inliers} localization(s) agree on it, the minimum consensus is "
            f"{options.recall_min_inliers}",
        )

    k = nearest[answered]
    pos, rot = _residuals(T_WG[:3, :3], T_WG[:3, 3], loc_p[k], loc_R[k], at.positions[k], at.rotations[k])
    localized = tuple(int(np.count_nonzero((pos <= m) & (rot <= d))) for m, d in thresholds)
    percent = tuple(100.0 * x / n_queries for x in localized)
    return AbsoluteRecall(
        thresholds=thresholds,
        percent=percent,
        localized=localized,
        queries=n_queries,
        answered=n_answered,
        T_WG=T_WG,
        inliers=n_inliers,
    )
