"""Literal, per-localization transcription of DESIGN.md §4.8 (paper mode and strict mode).

This is the baseline the vectorised scorer (`app.scoring.placerec`) is measured and checked
against: it follows the steps one localization and one reference step at a time, with 4x4 and 3x3
matrix products, exactly as the reference implementation (segway_DRIVE_benchmark,
`variance_localization_frequency.py` + `differential_drive_model.py`) does, minus ROS: the tf
buffer is replaced by a bisection over the sorted stamps (the authors scan the whole reference for
every pair, which is the same list, only slower). Written independently of app.scoring on purpose.

Inputs are plain arrays: times int64 ns, positions (N, 3), quaternions (N, 4) x y z w.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

T_C_CP = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def quat_to_matrix(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_from_matrix(M):
    """Shepperd's method with tf's sign convention (w > 0 when the trace is positive)."""
    tr = M[0, 0] + M[1, 1] + M[2, 2] + 1.0
    q = [0.0, 0.0, 0.0, 0.0]
    if tr > 1.0:
        t = tr
        q[3] = t
        q[2] = M[1, 0] - M[0, 1]
        q[1] = M[0, 2] - M[2, 0]
        q[0] = M[2, 1] - M[1, 2]
    else:
        i = 0
        if M[1, 1] > M[0, 0]:
            i = 1
        if M[2, 2] > M[i, i]:
            i = 2
        j, k = (i + 1) % 3, (i + 2) % 3
        t = M[i, i] - (M[j, j] + M[k, k]) + 1.0
        q[i] = t
        q[j] = M[i, j] + M[j, i]
        q[k] = M[k, i] + M[i, k]
        q[3] = M[k, j] - M[j, k]
    s = 0.5 / math.sqrt(t)
    return np.array([c * s for c in q])


def yaw_of_quat(q):
    q = q / np.linalg.norm(q)
    w = -q[3] if q[2] < 0 else q[3]
    theta = 2.0 * math.acos(max(-1.0, min(1.0, w)))
    if theta > math.pi:
        theta -= 2.0 * math.pi
    return theta


def yaw_of_matrix(T):
    return yaw_of_quat(quat_from_matrix(T[:3, :3]))


def make_T(p, R):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def inv(T):
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def slerp(q0, q1, r):
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1 = -q1
        dot = -dot
    theta = math.acos(min(1.0, dot))
    if theta == 0.0:
        return q0.copy()
    s = math.sin(theta)
    out = (math.sin((1 - r) * theta) / s) * q0 + (math.sin(r * theta) / s) * q1
    return out / np.linalg.norm(out)


class Reference:
    """Stamped T_WCp samples with tf-like lookups."""

    def __init__(self, t_ns, positions, quats):
        self.t = [int(x) for x in t_ns]
        self.T = []
        self.q = []
        for p, q in zip(positions, quats, strict=True):
            T = make_T(np.asarray(p, float), quat_to_matrix(np.asarray(q, float))) @ T_C_CP
            self.T.append(T)
            self.q.append(quat_from_matrix(T[:3, :3]))

    def lookup(self, t):
        if t < self.t[0] or t > self.t[-1]:
            return None
        i = bisect.bisect_right(self.t, t) - 1
        if self.t[i] == t:
            return self.T[i]
        r = (t - self.t[i]) / (self.t[i + 1] - self.t[i])
        p0, p1 = self.T[i][:3, 3], self.T[i + 1][:3, 3]
        q = slerp(self.q[i], self.q[i + 1], r)
        return make_T(p0 + (p1 - p0) * r, quat_to_matrix(q))

    def crop(self, t_a, T_a, t_k, T_k):
        """Pose list of step 6: ref(t_a) unless a stamp, samples in [t_a, t_k], ref(t_k) unless a stamp."""
        lo = bisect.bisect_left(self.t, t_a)
        hi = bisect.bisect_right(self.t, t_k) - 1
        poses = []
        if not (lo < len(self.t) and self.t[lo] == t_a):
            poses.append(T_a)
        for i in range(lo, hi + 1):
            poses.append(self.T[i])
        if not (hi >= 0 and self.t[hi] == t_k and hi >= lo):
            poses.append(T_k)
        return poses


def odometry_covariance(poses, a=0.03, b=0.01):
    P = np.zeros((3, 3))
    for prev, cur in zip(poses[:-1], poses[1:], strict=True):
        dT = inv(prev) @ cur
        dx, dy, dth = dT[0, 3], dT[1, 3], yaw_of_matrix(dT)
        theta = yaw_of_matrix(prev)
        c, s = math.cos(theta), math.sin(theta)
        Q = np.zeros((3, 3))
        Q[0, 0] = a * a * dx * dx + (a / 4) ** 2 * dth * dth
        Q[1, 1] = b * b * dy * dy
        Q[2, 2] = a * a * dth * dth + (4.01 * a) ** 2 * dx * dx
        Q[0, 2] = Q[2, 0] = a * a * 2 * dth * dx
        F = np.array([[1.0, 0.0, -s * dx - c * dy], [0.0, 1.0, c * dx - s * dy], [0.0, 0.0, 1.0]])
        W = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        P = F @ P @ F.T + W @ Q @ W.T
    return P


def evaluate(
    ref_t_ns,
    ref_positions,
    ref_quats,
    loc_t_ns,
    loc_positions,
    loc_quats,
    mode="paper",
    interval_m=5.0,
    gravity_deg=15.0,
    gate=9.348,
):
    ref = Reference(ref_t_ns, ref_positions, ref_quats)
    n = len(loc_t_ns)
    weights = [0.0] * n
    failures = 0
    distances = []
    covariances = []
    loc_T = [
        make_T(np.asarray(p, float), quat_to_matrix(np.asarray(q, float))) @ T_C_CP
        for p, q in zip(loc_positions, loc_quats, strict=True)
    ]
    ref_at = [ref.lookup(int(t)) for t in loc_t_ns]
    loc_cov = np.diag([0.1**2, 0.1**2, 0.0076])
    if n >= 2:
        anchor = None
        for k in range(n):
            if ref_at[k] is None:
                continue
            c = (ref_at[k][:3, :3] @ loc_T[k][:3, :3].T)[2, 2]
            if not math.acos(max(-1.0, min(1.0, c))) < math.radians(gravity_deg):
                weights[k] += 1.0
                failures += 2
                continue
            if anchor is None:
                anchor = k
                continue
            a = anchor
            T_ref = inv(ref_at[a]) @ ref_at[k]
            T_loc = inv(loc_T[a]) @ loc_T[k]
            D = T_loc @ inv(T_ref)
            delta = np.array([D[0, 3], D[1, 3], yaw_of_matrix(D)])
            poses = ref.crop(int(loc_t_ns[a]), ref_at[a], int(loc_t_ns[k]), ref_at[k])
            sigma = odometry_covariance(poses) + 2 * loc_cov
            d2 = float(delta @ np.linalg.inv(sigma) @ delta)
            d = math.sqrt(max(d2, 0.0))
            distances.append(d)
            covariances.append(sigma)
            failed = d > gate if mode == "paper" else d2 > gate
            if failed:
                weights[a] += 0.5
                weights[k] += 0.5
                failures += 1
            anchor = k
    for k in range(2, n):
        if weights[k - 2] == 1.0 and weights[k - 1] == 1.0 and weights[k] == 1.0:
            weights[k - 1] = 0.0

    ref_p = [T[:3, 3] for T in ref.T]
    cum = [0.0]
    for p0, p1 in zip(ref_p[:-1], ref_p[1:], strict=True):
        cum.append(cum[-1] + math.sqrt(float(np.sum((p1 - p0) ** 2))))
    length = cum[-1]
    duration = (ref.t[-1] - ref.t[0]) / 1e9
    n_fp = failures / 2.0
    n_tp = n - n_fp
    t0 = ref.t[0]
    ref_s = [(t - t0) * 1e-9 for t in ref.t]
    n_bins = max(1, math.ceil(length / interval_m))
    bins = [0] * n_bins
    for k in range(n):
        t = int(loc_t_ns[k])
        if weights[k] < 1.0 and ref.t[0] <= t <= ref.t[-1]:
            d = float(np.interp((t - t0) * 1e-9, ref_s, cum))
            bins[min(int(math.floor(d / interval_m)), n_bins - 1)] += 1
    binned = sum(bins)
    s_prf = float(np.std(np.array(bins, float)) * n_bins / binned) if binned else None
    return {
        "weights": weights,
        "n_fp": n_fp,
        "n_tp": n_tp,
        "length_m": length,
        "duration_s": duration,
        "s_prf": s_prf,
        "distances": distances,
        "covariances": covariances,
        "bins": bins,
    }
