"""Batched rigid-body geometry on numpy arrays; no per-pose Python loops.

Conventions: rotation matrices (N, 3, 3), homogeneous transforms (N, 4, 4), quaternions Hamilton
with scalar last (x, y, z, w) as in TUM files and scipy.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from app.scoring.types import FloatArray

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation


def _rotation() -> type[Rotation]:
    # scipy.spatial costs ~0.4 s to import (it pulls in scipy.sparse); import it on first use so
    # commands that never need it (`drivebench evaluate` on TUM files) start fast.
    from scipy.spatial.transform import Rotation

    return Rotation


def quat_to_matrix(quat_xyzw: FloatArray) -> FloatArray:
    """(N, 4) unit quaternions (x, y, z, w) -> (N, 3, 3) rotation matrices."""
    return np.asarray(_rotation().from_quat(quat_xyzw).as_matrix(), dtype=np.float64)


def matrix_to_quat(rotations: FloatArray) -> FloatArray:
    """(N, 3, 3) rotation matrices -> (N, 4) unit quaternions (x, y, z, w)."""
    return np.asarray(_rotation().from_matrix(rotations).as_quat(), dtype=np.float64)


def se3_from_rt(rotations: FloatArray, translations: FloatArray) -> FloatArray:
    """(N, 3, 3) and (N, 3) -> (N, 4, 4) homogeneous transforms."""
    n = rotations.shape[0]
    T = np.zeros((n, 4, 4), dtype=np.float64)
    T[:, :3, :3] = rotations
    T[:, :3, 3] = translations
    T[:, 3, 3] = 1.0
    return T


def se3_inverse(T: FloatArray) -> FloatArray:
    """Inverse of (..., 4, 4) rigid transforms, using R^T rather than a general inverse."""
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def relative_transforms(T_a: FloatArray, T_b: FloatArray) -> FloatArray:
    """(N, 4, 4), (N, 4, 4) -> T_a^-1 T_b for each row."""
    return se3_inverse(T_a) @ T_b


def rotation_angle_rad(rotations: FloatArray) -> FloatArray:
    """Geodesic angle of (N, 3, 3) rotations in radians, in [0, pi].

    Uses the rotation-vector norm (via the quaternion), which is accurate near 0 and near pi,
    unlike `arccos((trace - 1) / 2)`.
    """
    return np.asarray(_rotation().from_matrix(rotations).magnitude(), dtype=np.float64)


def rotation_angle_deg(rotations: FloatArray) -> FloatArray:
    """Geodesic angle of (N, 3, 3) rotations in degrees."""
    return np.degrees(rotation_angle_rad(rotations))


def yaw_rad(rotations: FloatArray) -> FloatArray:
    """Heading about +z of (N, 3, 3) rotations: atan2(R[1,0], R[0,0]) in (-pi, pi]."""
    return np.arctan2(rotations[:, 1, 0], rotations[:, 0, 0])


def rot_z(theta_rad: FloatArray) -> FloatArray:
    """(N,) angles -> (N, 3, 3) rotations about +z."""
    c, s = np.cos(theta_rad), np.sin(theta_rad)
    R = np.zeros((np.shape(theta_rad)[0], 3, 3), dtype=np.float64)
    R[:, 0, 0], R[:, 0, 1] = c, -s
    R[:, 1, 0], R[:, 1, 1] = s, c
    R[:, 2, 2] = 1.0
    return R


# T_C_Cp of DESIGN.md §3.1: maps pseudo-camera coordinates (x fwd, y left, z up) into the camera
# frame C (x right, y down, z forward).
R_C_CP: FloatArray = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
T_C_CP: FloatArray = np.eye(4)
T_C_CP[:3, :3] = R_C_CP
R_C_CP.setflags(write=False)
T_C_CP.setflags(write=False)


# Quaternion algebra on (N, 4) arrays (x, y, z, w), used by the metrics because composing
# quaternions is several times cheaper than composing (N, 3, 3) matrices and as accurate.


def quat_conjugate(q: FloatArray) -> FloatArray:
    """(..., 4) unit quaternions -> their inverses."""
    out = np.array(q, dtype=np.float64, copy=True)
    out[..., :3] *= -1.0
    return out


def quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product a ⊗ b of (N, 4) (or broadcastable) quaternions; rotation a∘b."""
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.float64)
    out[..., 0] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 1] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 2] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 3] = aw * bw - ax * bx - ay * by - az * bz
    return out


def quat_rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate (N, 3) vectors by (N, 4) unit quaternions: R(q) v, via v + 2w(u×v) + 2u×(u×v)."""
    ux, uy, uz, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    cx = 2.0 * (uy * vz - uz * vy)
    cy = 2.0 * (uz * vx - ux * vz)
    cz = 2.0 * (ux * vy - uy * vx)
    out = np.empty(np.broadcast_shapes((*q.shape[:-1], 3), v.shape), dtype=np.float64)
    out[..., 0] = vx + w * cx + (uy * cz - uz * cy)
    out[..., 1] = vy + w * cy + (uz * cx - ux * cz)
    out[..., 2] = vz + w * cz + (ux * cy - uy * cx)
    return out


def quat_angle_rad(q: FloatArray) -> FloatArray:
    """Geodesic angle in [0, pi] of (N, 4) unit quaternions: 2 atan2(|v|, |w|), stable at 0 and pi."""
    return 2.0 * np.arctan2(np.sqrt(np.einsum("...i,...i->...", q[..., :3], q[..., :3])), np.abs(q[..., 3]))


def quat_from_matrix(rotation: FloatArray) -> FloatArray:
    """One (3, 3) rotation -> (4,) unit quaternion (x, y, z, w), w >= 0 (Shepperd's method: the
    branch of the largest diagonal term keeps it accurate; numpy only, no scipy import)."""
    R = np.asarray(rotation, dtype=np.float64)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    k = int(np.argmax([R[0, 0], R[1, 1], R[2, 2], trace]))
    if k == 3:
        w = 0.5 * np.sqrt(1.0 + trace)
        q = np.array([(R[2, 1] - R[1, 2]), (R[0, 2] - R[2, 0]), (R[1, 0] - R[0, 1]), 4.0 * w * w]) / (4.0 * w)
    else:
        i, j, m = k, (k + 1) % 3, (k + 2) % 3
        v = 0.5 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[m, m])
        q = np.empty(4)
        q[i] = v
        q[j] = (R[j, i] + R[i, j]) / (4.0 * v)
        q[m] = (R[m, i] + R[i, m]) / (4.0 * v)
        q[3] = (R[m, j] - R[j, m]) / (4.0 * v)
    q /= np.linalg.norm(q)
    return q if q[3] >= 0.0 else -q


def matrix_from_quat(q: FloatArray) -> FloatArray:
    """One (4,) unit quaternion (x, y, z, w) -> (3, 3) rotation (numpy only)."""
    x, y, z, w = (float(c) for c in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# The same operations on component-major arrays: quaternions (4, N) with rows x, y, z, w and
# vectors (3, N). Each row is contiguous, so every product runs at full memory speed; the metrics
# over 10^6 poses use these (the (N, 4) forms above stride through memory and are ~4x slower).


def cm_quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """(4, N) ⊗ (4, N) -> (4, N); either side may be (4, 1) (one rotation for all)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        )
    )


def cm_quat_conjugate(q: FloatArray) -> FloatArray:
    """(4, N) -> (4, N) inverse rotations."""
    return np.stack((-q[0], -q[1], -q[2], q[3]))


def cm_quat_rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate (3, N) vectors by (4, N) unit quaternions."""
    ux, uy, uz, w = q
    vx, vy, vz = v
    cx = 2.0 * (uy * vz - uz * vy)
    cy = 2.0 * (uz * vx - ux * vz)
    cz = 2.0 * (ux * vy - uy * vx)
    return np.stack(
        (
            vx + w * cx + (uy * cz - uz * cy),
            vy + w * cy + (uz * cx - ux * cz),
            vz + w * cz + (ux * cy - uy * cx),
        )
    )


def cm_relative_angle_rad(
    a: FloatArray | Sequence[FloatArray], b: FloatArray | Sequence[FloatArray]
) -> FloatArray:
    """Geodesic angle of a⁻¹ ⊗ b for (4, N) unit quaternions, computed from both parts of the
    product (2 atan2(|v|, |w|)), so small angles keep full relative precision."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    # a⁻¹ ⊗ b = (aw b_v − bw a_v − a_v × b_v,  aw bw + a_v · b_v)
    vx = aw * bx - bw * ax - (ay * bz - az * by)
    vy = aw * by - bw * ay - (az * bx - ax * bz)
    vz = aw * bz - bw * az - (ax * by - ay * bx)
    w = aw * bw + ax * bx + ay * by + az * bz
    return 2.0 * np.arctan2(np.sqrt(vx * vx + vy * vy + vz * vz), np.abs(w))
