"""Aligning the estimate to the reference on matched poses (DESIGN.md §4.3).

The result is a similarity `S = (s, R, t)` applied as `p' = s R p + t`, `R' = R R_est`:

- `none`:   identity.
- `se3`:    Umeyama (1991) on positions with the reflection fix, s = 1; the same arithmetic as evo's
            `umeyama_alignment` (cross-covariance `Σ (y - ȳ)(x - x̄)ᵀ / n`, SVD, `S = diag(1, 1, ±1)`).
- `sim3`:   Umeyama with scale `s = tr(D S) / σ_x²`.
- `posyaw`: 4-DOF, rotation about z only (gravity-aligned worlds): the yaw maximising
            `Σ b·R(θ)a` over centred xy positions, `θ = atan2(H_xy − H_yx, H_xx + H_yy)` with
            `H = Σ a bᵀ` the 2x2 cross-covariance; translation from the centroids (x, y and z).
- `origin`: the first matched poses made to coincide, `T = T_ref,0 T_est,0⁻¹` (evo's `align_origin`).

Two checks turn fits that would give meaningless numbers into `AlignmentError`s:

- se3 / sim3 on nearly collinear positions: rotation about the line is fixed only by the noise
  across it (a 20 m corridor with 5 cm noise fits a ~20° spurious roll), so the second singular
  value of the centred positions must reach `NEAR_COLLINEAR_RATIO` of the first.
- posyaw on frames that are not both gravity-aligned (e.g. a VO estimate in its first camera frame,
  z forward): a rotation about z cannot undo a tilt, so the median tilt of the per-pose world
  misalignment `R_ref,i (R R_est,i)ᵀ` must stay below `POSYAW_MAX_TILT_DEG`. That is the angle
  between the world's up direction seen from the reference body, `R_ref,iᵀ e_z`, and from the
  aligned estimate body, `(R R_est,i)ᵀ e_z`. Unlike the angle between the body z axes
  (`R_ref,i e_z` vs `R R_est,i e_z`, the same for z-up bodies) it does not depend on the body
  convention: for camera poses (z forward) a world tilted about the direction of travel leaves the
  forward axes nearly parallel, while the up direction seen from the camera turns by the full tilt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.scoring.errors import AlignmentError
from app.scoring.geometry import cm_quat_multiply, matrix_from_quat, quat_from_matrix, quat_multiply
from app.scoring.options import Alignment
from app.scoring.types import FloatArray

NEAR_COLLINEAR_RATIO = 0.01
"""se3 / sim3: second singular value of the centred positions below this fraction of the first (the
ratio of the standard deviations across and along the main direction) is nearly collinear. A 20 m
straight corridor (std 5.8 m along) with 5 cm noise has a ratio of 0.9 %; a loop with 1 m between
its legs, 8 %."""

POSYAW_MAX_TILT_DEG = 30.0
"""posyaw: a median tilt (deg, see `z_tilt_deg`) above this means the two worlds are not both
gravity-aligned. Roll / pitch errors and drift of a real estimate stay far below it;
an estimate expressed in a camera frame (z forward) is tilted by ~90°."""


def _readonly(*arrays: FloatArray) -> None:
    """Results are immutable values: their arrays are made read-only (a flag, not a copy)."""
    for array in arrays:
        array.setflags(write=False)


@dataclass(frozen=True, eq=False)
class AlignmentResult:
    """`p_aligned = scale * rotation @ p_est + translation`; rotation (3, 3), translation (3,) metres."""

    method: Alignment
    scale: float
    rotation: FloatArray
    translation: FloatArray
    z_tilt_median_deg: float | None = None
    """Median over the matched poses of `z_tilt_deg` (deg): how far the aligned estimate's world is
    tilted from the reference's; None when orientations were not given (or for `none`)."""

    def __post_init__(self) -> None:
        _readonly(self.rotation, self.translation)

    @property
    def quat_xyzw(self) -> FloatArray:
        return quat_from_matrix(self.rotation)

    def apply(self, positions: FloatArray, quat_xyzw: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Aligned (N, 3) positions and (N, 4) orientations of the estimate."""
        if self.method is Alignment.NONE:
            return positions, quat_xyzw
        p = self.scale * (positions @ self.rotation.T) + self.translation
        q = quat_multiply(np.broadcast_to(self.quat_xyzw, quat_xyzw.shape), quat_xyzw)
        return p, q

    def apply_cm(self, positions: FloatArray, quat: FloatArray) -> tuple[FloatArray, FloatArray]:
        """`apply` on component-major (3, N) positions and (4, N) quaternions."""
        if self.method is Alignment.NONE:
            return positions, quat
        p = (self.scale * self.rotation) @ positions + self.translation[:, None]
        q = cm_quat_multiply(self.quat_xyzw[:, None], quat)
        return p, q

    def to_dict(self) -> dict[str, object]:
        return {
            "method": self.method.value,
            "scale": float(self.scale),
            "rotation": self.rotation.tolist(),
            "translation": self.translation.tolist(),
            "z_tilt_median_deg": self.z_tilt_median_deg,
        }


def identity_alignment(method: Alignment = Alignment.NONE) -> AlignmentResult:
    return AlignmentResult(method, 1.0, np.eye(3), np.zeros(3))


def _check_spread(points: FloatArray, name: str, method: Alignment, planar: bool = False) -> None:
    """Singular values of the centred (3, N) points (an SVD of N x 3 is cheap: QR first)."""
    centred = points - points.mean(axis=1, keepdims=True)
    if planar:
        centred = centred[:2]
    sv = np.linalg.svd(centred.T, compute_uv=False)
    where = "in x-y" if planar else "in space"
    if not (sv[0] > 0.0):
        raise AlignmentError(f"{method.value} alignment undefined: {name} positions have zero spread {where}")
    if not planar and sv[1] < NEAR_COLLINEAR_RATIO * sv[0]:
        raise AlignmentError(
            f"{method.value} alignment undefined: {name} positions are (nearly) collinear, spread "
            f"across the main direction {sv[1] / sv[0]:.2%} of the spread along it "
            f"(needs >= {NEAR_COLLINEAR_RATIO:.0%}): the rotation about that line would be fitted "
            "to noise; use --align posyaw for gravity-aligned frames"
        )


def _rows(quat_xyzw: FloatArray) -> tuple[tuple[FloatArray, FloatArray, FloatArray], ...]:
    """(N, 4) unit quaternions (x, y, z, w) -> the three rows of their rotation matrices, each as
    three (N,) component arrays."""
    x, y, z, w = quat_xyzw.T
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)),
        (2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)),
        (2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)),
    )


def z_tilt_deg(rotation: FloatArray, ref_quat_xyzw: FloatArray, est_quat_xyzw: FloatArray) -> FloatArray:
    """(N,) tilt (deg) of the world misalignment `R_ref,i (R R_est,i)ᵀ` for (N, 4) matched
    orientations: the angle between the up direction seen from each body, `a = R_ref,iᵀ e_z` (the
    third row of R_ref,i) and `b = R_est,iᵀ Rᵀ e_z`, as atan2(|a × b|, a · b) (accurate at small and
    large angles). Component arrays, no stacking: this runs on every pose of a posyaw evaluation."""
    ax, ay, az = _rows(ref_quat_xyzw)[2]
    r0, r1, r2 = (float(v) for v in rotation[2])  # Rᵀ e_z
    est_rows = _rows(est_quat_xyzw)
    if r0 == 0.0 and r1 == 0.0:  # posyaw: R e_z = e_z, b is the third row of R_est,i
        bx, by, bz = (r2 * c for c in est_rows[2])
    else:
        bx, by, bz = (r0 * est_rows[0][k] + r1 * est_rows[1][k] + r2 * est_rows[2][k] for k in range(3))
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    sin = np.sqrt(cx * cx + cy * cy + cz * cz)
    cos = ax * bx + ay * by + az * bz
    return np.degrees(np.arctan2(sin, cos))


def umeyama(est: FloatArray, ref: FloatArray, with_scale: bool) -> tuple[FloatArray, FloatArray, float]:
    """Least-squares (R, t, s) with ref ≈ s R est + t; (3, N) inputs. evo's arithmetic, vectorised:
    cross-covariance Σ (y − ȳ)(x − x̄)ᵀ / n, its SVD, the reflection fix, s = tr(D S) / σ_x²."""
    n = est.shape[1]
    mean_x = est.mean(axis=1)
    mean_y = ref.mean(axis=1)
    x = est - mean_x[:, None]
    y = ref - mean_y[:, None]
    sigma_x = float(np.einsum("ij,ij->", x, x)) / n
    cov_xy = (y @ x.T) / n
    u, d, v = np.linalg.svd(cov_xy)
    if np.count_nonzero(d > np.finfo(d.dtype).eps) < 2:
        raise AlignmentError("alignment undefined: degenerate cross-covariance (rank < 2)")
    s = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(v) < 0.0:
        s[2, 2] = -1.0  # reflection fix (Kabsch)
    r = u @ s @ v
    c = float(np.trace(np.diag(d) @ s)) / sigma_x if with_scale else 1.0
    t = mean_y - c * (r @ mean_x)
    return r, t, c


def posyaw(est: FloatArray, ref: FloatArray) -> tuple[FloatArray, FloatArray]:
    """4-DOF (R_z(θ), t) minimising Σ ‖ref − (R_z est + t)‖²; (3, N) inputs."""
    mean_x = est.mean(axis=1)
    mean_y = ref.mean(axis=1)
    a = est[:2] - mean_x[:2, None]
    b = ref[:2] - mean_y[:2, None]
    h = a @ b.T  # 2x2: h[k, l] = Σ a_k b_l
    sin_part = h[0, 1] - h[1, 0]
    cos_part = h[0, 0] + h[1, 1]
    if sin_part == 0.0 and cos_part == 0.0:
        raise AlignmentError("posyaw alignment undefined: yaw is not determined by the x-y positions")
    theta = np.arctan2(sin_part, cos_part)
    c, s = np.cos(theta), np.sin(theta)
    r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    t = mean_y - r @ mean_x
    return r, t


def fit_alignment(
    method: Alignment | str,
    ref_positions: FloatArray,
    est_positions: FloatArray,
    ref_quat_xyzw: FloatArray | None = None,
    est_quat_xyzw: FloatArray | None = None,
) -> AlignmentResult:
    """Fit the alignment of matched estimate poses onto reference poses (rows correspond).

    Positions (N, 3) metres; orientations (N, 4) quaternions (x, y, z, w), all N matched poses (only
    the first is used by `origin`; posyaw uses all of them to check that both worlds are
    gravity-aligned, and skips that check when they are not given)."""
    method = Alignment(method)
    n = ref_positions.shape[0]
    if method is Alignment.NONE:
        return identity_alignment()
    if method is Alignment.ORIGIN:
        if n < 1 or ref_quat_xyzw is None or est_quat_xyzw is None:
            raise AlignmentError("origin alignment needs at least one matched pose with orientation")
        R_ref = matrix_from_quat(ref_quat_xyzw[0])
        R_est = matrix_from_quat(est_quat_xyzw[0])
        R = R_ref @ R_est.T
        t = ref_positions[0] - R @ est_positions[0]
        return AlignmentResult(method, 1.0, R, t, _median_tilt(R, ref_quat_xyzw, est_quat_xyzw))
    if n < 3:
        raise AlignmentError(f"{method.value} alignment needs at least 3 matched poses, got {n}")
    # (3, N) from here: free when the caller passes transposed component-major arrays
    ref_cm = np.ascontiguousarray(ref_positions.T)
    est_cm = np.ascontiguousarray(est_positions.T)
    if method is Alignment.POSYAW:
        _check_spread(est_cm, "estimate", method, planar=True)
        _check_spread(ref_cm, "reference", method, planar=True)
        R, t = posyaw(est_cm, ref_cm)
        tilt = _median_tilt(R, ref_quat_xyzw, est_quat_xyzw)
        if tilt is not None and tilt > POSYAW_MAX_TILT_DEG:
            raise AlignmentError(
                "posyaw needs gravity-aligned frames: the estimate's z axis is tilted by a median "
                f"{tilt:.1f}° from the reference's (limit {POSYAW_MAX_TILT_DEG:g}°); express the "
                "estimate in a z-up world or use --align se3"
            )
        return AlignmentResult(method, 1.0, R, t, tilt)
    _check_spread(est_cm, "estimate", method)
    _check_spread(ref_cm, "reference", method)
    R, t, s = umeyama(est_cm, ref_cm, with_scale=method is Alignment.SIM3)
    if not (np.isfinite(s) and s > 0.0):
        raise AlignmentError(f"sim3 alignment undefined: scale {s!r}")
    return AlignmentResult(method, s, R, t, _median_tilt(R, ref_quat_xyzw, est_quat_xyzw))


def _median_tilt(
    rotation: FloatArray, ref_quat_xyzw: FloatArray | None, est_quat_xyzw: FloatArray | None
) -> float | None:
    """Median of `z_tilt_deg` over the matched poses, None without (matching) orientations."""
    if ref_quat_xyzw is None or est_quat_xyzw is None:
        return None
    if ref_quat_xyzw.shape != est_quat_xyzw.shape or ref_quat_xyzw.shape[0] == 0:
        return None
    return float(np.median(z_tilt_deg(rotation, ref_quat_xyzw, est_quat_xyzw)))
