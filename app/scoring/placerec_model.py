"""The authors' planar conventions and odometry covariance model (DESIGN.md §4.8 steps 5–6).

Everything here is batched over arrays; nothing loops over poses in Python.

The covariance of the reference's relative motion between two localizations a and k follows the
differential-drive model of the reference implementation (segway_DRIVE_benchmark,
`differential_drive_model.py`): from `P = 0`, for each step of the pose list between them,
`P <- F P F^T + W Q W^T`. The Jacobian `F = [[1, 0, v_x], [0, 1, v_y], [0, 0, 1]]` only shears the
heading column, so products of F's add their `v`s: `F_n ... F_{i+1} = [[I, u_i], [0, 1]]` with
`u_i = v_{i+1} + ... + v_n`. Unrolling the recurrence therefore gives the closed form

    P_n = sum_i  Phi(u_i) G_i Phi(u_i)^T,   Phi(u) = [[I, u], [0, 1]],   G_i = W_i Q_i W_i^T,

whose terms are independent of each other: every step of every localization interval is computed
at once, and the per-interval sums are bin counts. `u_i` is a suffix sum of `v` inside the
interval, taken as a difference of one global cumulative sum (`v` are metre-scale, so the
cancellation costs ~1e-16 times the site's extent per step, far below the tests' 1e-12).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.scoring.types import FloatArray, IntArray

# Indices of the six distinct entries of a symmetric 3x3 matrix, in the order used below.
_SYM = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def tf_quaternion_from_matrix(rotations: FloatArray) -> FloatArray:
    """(N, 3, 3) rotations -> (N, 4) quaternions (x, y, z, w) with ROS tf's sign convention.

    `tf.transformations.quaternion_from_matrix` (Shepperd's method on the 4x4 matrix): when the
    trace is positive w > 0, otherwise the component of the largest diagonal element is positive.
    The sign only matters to `authors_yaw` when q_z is exactly 0, but reproducing it costs nothing.
    """
    R = np.asarray(rotations, dtype=np.float64)
    trace4 = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] + 1.0  # trace of the homogeneous 4x4 matrix
    # The w branch (trace > 0) for every row; the few others are overwritten below.
    q = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1], trace4], axis=1)
    scale_t = trace4.copy()
    w_branch = trace4 > 1.0
    ob = np.flatnonzero(~w_branch)
    if ob.size:
        Ro = R[ob]
        diag = np.stack([Ro[:, 0, 0], Ro[:, 1, 1], Ro[:, 2, 2]], axis=1)
        # tf's choice: i = 0; i = 1 if M11 > M00; i = 2 if M22 > M_ii (strict comparisons).
        i = np.where(diag[:, 1] > diag[:, 0], 1, 0)
        i = np.where(diag[:, 2] > diag[np.arange(ob.size), i], 2, i)
        j = (i + 1) % 3
        k = (i + 2) % 3
        r = np.arange(ob.size)
        t = Ro[r, i, i] - (Ro[r, j, j] + Ro[r, k, k]) + 1.0
        sub = np.empty((ob.size, 4), dtype=np.float64)
        sub[r, i] = t
        sub[r, j] = Ro[r, i, j] + Ro[r, j, i]
        sub[r, k] = Ro[r, k, i] + Ro[r, i, k]
        sub[:, 3] = Ro[r, k, j] - Ro[r, j, k]
        q[ob] = sub
        scale_t[ob] = t
    q *= (0.5 / np.sqrt(scale_t))[:, None]
    return q


def authors_yaw(quat_xyzw: FloatArray) -> FloatArray:
    """The reference implementation's `to_yaw_angle_quat` on (N, 4) quaternions -> (N,) radians.

    Normalise q, negate it if q_z < 0, `theta = 2 acos(q_w)`, `theta -= 2 pi` if `theta > pi`: the
    full rotation angle signed by the z component of its axis (the yaw for planar rotations).
    `q_w` is clipped to [-1, 1] against rounding (the original would raise a domain error).
    """
    q = quat_xyzw / np.linalg.norm(quat_xyzw, axis=1, keepdims=True)
    w = np.where(q[:, 2] < 0.0, -q[:, 3], q[:, 3])
    theta = 2.0 * np.arccos(np.clip(w, -1.0, 1.0))
    return np.where(theta > np.pi, theta - 2.0 * np.pi, theta)


def authors_yaw_of_matrix(rotations: FloatArray) -> FloatArray:
    """`authors_yaw` of (N, 3, 3) rotations via tf's quaternion convention -> (N,) radians."""
    return authors_yaw(tf_quaternion_from_matrix(rotations))


@dataclass(frozen=True)
class DriftModel:
    """Drift ratios of the differential-drive model (reference implementation's defaults).

    `along_track` a scales the along-track variance per metre squared, `cross_track` b the
    cross-track one; the heading terms use `a/4` (angle -> distance) and `4.01 a` (distance ->
    angle), which keeps Q positive definite.
    """

    along_track: float = 0.03
    cross_track: float = 0.01


@dataclass(frozen=True, eq=False)
class StepTerms:
    """Per-step quantities of the recurrence for S steps.

    - `G` (S, 6): the distinct entries (00, 01, 02, 11, 12, 22) of `W Q W^T` (rad for index 2, m)
    - `v` (S, 2): the heading column of `F` minus the identity, `(-s dx - c dy, c dx - s dy)`, m
    """

    G: FloatArray
    v: FloatArray


def step_terms(
    dx: FloatArray, dy: FloatArray, dtheta: FloatArray, theta_prev: FloatArray, model: DriftModel
) -> StepTerms:
    """Q, F and W of DESIGN.md §4.8 step 6 for S steps, from the step's motion `(dx, dy, dtheta)`
    in the previous pose's frame (m, m, rad) and the previous pose's yaw `theta_prev` (rad).

    Q = [[a^2 dx^2 + (a/4)^2 dth^2, 0, 2 a^2 dth dx], [0, b^2 dy^2, 0],
         [2 a^2 dth dx, 0, a^2 dth^2 + (4.01 a)^2 dx^2]];  W = rot_z(theta_prev) (3x3).
    """
    a, b = model.along_track, model.cross_track
    a2, b2 = a * a, b * b
    ad2 = (a / 4.0) ** 2
    da2 = (a * 4.01) ** 2
    dx2, dy2, dth2 = dx * dx, dy * dy, dtheta * dtheta
    q00 = a2 * dx2 + ad2 * dth2
    q11 = b2 * dy2
    q22 = a2 * dth2 + da2 * dx2
    q02 = a2 * 2.0 * dtheta * dx
    c, s = np.cos(theta_prev), np.sin(theta_prev)
    # W Q W^T with W = [[c, -s, 0], [s, c, 0], [0, 0, 1]] and Q01 = Q12 = 0.
    G = np.empty((dx.shape[0], 6), dtype=np.float64)
    G[:, 0] = c * c * q00 + s * s * q11
    G[:, 1] = c * s * q00 - s * c * q11
    G[:, 2] = c * q02
    G[:, 3] = s * s * q00 + c * c * q11
    G[:, 4] = s * q02
    G[:, 5] = q22
    v = np.stack([-s * dx - c * dy, c * dx - s * dy], axis=1)
    return StepTerms(G=G, v=v)


def propagate(G: FloatArray, u: FloatArray) -> FloatArray:
    """The contributions `Phi(u) G Phi(u)^T` of S steps, as (S, 6) distinct entries.

    `Phi(u) = [[1, 0, u_x], [0, 1, u_y], [0, 0, 1]]`; `G` (S, 6) as in `StepTerms`, `u` (S, 2).
    """
    ux, uy = u[:, 0], u[:, 1]
    g00, g01, g02, g11, g12, g22 = (G[:, i] for i in range(6))
    out = np.empty_like(G)
    out[:, 0] = g00 + 2.0 * ux * g02 + ux * ux * g22
    out[:, 1] = g01 + ux * g12 + uy * g02 + ux * uy * g22
    out[:, 2] = g02 + ux * g22
    out[:, 3] = g11 + 2.0 * uy * g12 + uy * uy * g22
    out[:, 4] = g12 + uy * g22
    out[:, 5] = g22
    return out


def symmetric_from_entries(entries: FloatArray) -> FloatArray:
    """(M, 6) distinct entries (00, 01, 02, 11, 12, 22) -> (M, 3, 3) symmetric matrices."""
    out = np.empty((entries.shape[0], 3, 3), dtype=np.float64)
    for column, (r, c) in enumerate(_SYM):
        out[:, r, c] = entries[:, column]
        out[:, c, r] = entries[:, column]
    return out


def relative_planar_motion(
    p_prev: FloatArray, R_prev: FloatArray, p_cur: FloatArray, R_cur: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """`dT = T_prev^-1 T_cur` for S steps -> (dx, dy, authors_yaw(dT)), each (S,).

    Positions (S, 3) m, rotations (S, 3, 3), all in the same world frame.
    """
    R_prev_T = np.swapaxes(R_prev, 1, 2)
    dR = R_prev_T @ R_cur
    dp = (R_prev_T @ (p_cur - p_prev)[:, :, None])[:, :, 0]
    return dp[:, 0], dp[:, 1], authors_yaw_of_matrix(dR)


@dataclass(frozen=True, eq=False)
class ReferenceSteps:
    """The N-1 steps between consecutive reference samples, computed once per evaluation.

    - `terms`  StepTerms over the N-1 steps (step i goes from sample i to sample i+1)
    - `cum_v`  (N, 2): `cum_v[m] = v_0 + ... + v_{m-1}` (cum_v[0] = 0)
    - `yaw`    (N,) authors' yaw of every sample's rotation, rad
    """

    terms: StepTerms
    cum_v: FloatArray
    yaw: FloatArray


def reference_steps(positions: FloatArray, rotations: FloatArray, model: DriftModel) -> ReferenceSteps:
    """Per-step terms of the reference samples: positions (N, 3) m, rotations (N, 3, 3) R_WCp."""
    yaw = authors_yaw_of_matrix(rotations)
    dx, dy, dth = relative_planar_motion(positions[:-1], rotations[:-1], positions[1:], rotations[1:])
    terms = step_terms(dx, dy, dth, yaw[:-1], model)
    cum_v = np.zeros((positions.shape[0], 2), dtype=np.float64)
    np.cumsum(terms.v, axis=0, out=cum_v[1:])
    return ReferenceSteps(terms=terms, cum_v=cum_v, yaw=yaw)


def interval_covariances(
    t_ns: IntArray,
    positions: FloatArray,
    rotations: FloatArray,
    steps: ReferenceSteps,
    start_t_ns: IntArray,
    start_p: FloatArray,
    start_R: FloatArray,
    end_t_ns: IntArray,
    end_p: FloatArray,
    end_R: FloatArray,
    model: DriftModel,
) -> FloatArray:
    """`Sigma_odom(a -> k)` for M intervals at once -> (M, 3, 3) (m^2, m rad, rad^2).

    Reference samples `t_ns` (N,), `positions` (N, 3), `rotations` (N, 3, 3) with precomputed
    `steps`; interval j runs from time `start_t_ns[j]` (pose `start_p`, `start_R`, the reference
    pose at that time) to `end_t_ns[j] > start_t_ns[j]`, both inside the reference's time range.

    The pose list of interval j (DESIGN.md §4.8 step 6): the start pose unless its time is a sample
    stamp, every sample with `t_a <= stamp <= t_k`, then the end pose unless its time is a stamp.
    """
    m = start_t_ns.shape[0]
    out = np.zeros((m, 6), dtype=np.float64)
    if m == 0:
        return symmetric_from_entries(out)
    lo = np.searchsorted(t_ns, start_t_ns, side="left")  # first sample with stamp >= t_a
    hi = np.searchsorted(t_ns, end_t_ns, side="right") - 1  # last sample with stamp <= t_k
    n_samples = hi - lo + 1  # samples inside [t_a, t_k]; 0 when both lie in one sample interval
    has_samples = n_samples > 0
    lo_c = np.minimum(lo, t_ns.shape[0] - 1)
    start_exact = has_samples & (t_ns[lo_c] == start_t_ns)
    end_exact = has_samples & (t_ns[np.maximum(hi, 0)] == end_t_ns)

    # Last step: sample hi -> end pose (only when there are samples and the end is no stamp).
    last = np.flatnonzero(has_samples & ~end_exact)
    v_last = np.zeros((m, 2), dtype=np.float64)
    if last.size:
        h = hi[last]
        dx, dy, dth = relative_planar_motion(positions[h], rotations[h], end_p[last], end_R[last])
        terms = step_terms(dx, dy, dth, steps.yaw[h], model)
        v_last[last] = terms.v
        out[last] += terms.G  # u = 0: nothing follows the last step

    # First step: start pose -> sample lo, or -> end pose when no sample lies in between.
    first = np.flatnonzero(~start_exact)
    if first.size:
        to_sample = has_samples[first]
        target = np.where(to_sample[:, None], positions[lo_c[first]], end_p[first])
        target_R = np.where(to_sample[:, None, None], rotations[lo_c[first]], end_R[first])
        dx, dy, dth = relative_planar_motion(start_p[first], start_R[first], target, target_R)
        yaw_start = authors_yaw_of_matrix(start_R[first])
        terms = step_terms(dx, dy, dth, yaw_start, model)
        hi_f = np.maximum(hi[first], 0)
        u = np.where(
            to_sample[:, None],
            steps.cum_v[hi_f] - steps.cum_v[lo_c[first]] + v_last[first],
            0.0,
        )
        out[first] += propagate(terms.G, u)

    # Inner steps: sample i -> i+1 for lo <= i < hi, all intervals concatenated.
    counts = np.maximum(n_samples - 1, 0)
    total = int(counts.sum())
    if total:
        owner = np.repeat(np.arange(m), counts)
        offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        step = lo[owner] + offsets
        u = steps.cum_v[hi[owner]] - steps.cum_v[step + 1] + v_last[owner]
        contrib = propagate(steps.terms.G[step], u)
        for column in range(6):
            out[:, column] += np.bincount(owner, weights=contrib[:, column], minlength=m)
    return symmetric_from_entries(out)
