"""Batched rigid-body geometry on numpy arrays; no per-pose Python loops.

Conventions: rotation matrices (N, 3, 3), homogeneous transforms (N, 4, 4), quaternions Hamilton
with scalar last (x, y, z, w) as in TUM files and scipy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]


def quat_to_matrix(quat_xyzw: FloatArray) -> FloatArray:
    """(N, 4) unit quaternions (x, y, z, w) -> (N, 3, 3) rotation matrices."""
    return np.asarray(Rotation.from_quat(quat_xyzw).as_matrix(), dtype=np.float64)


def matrix_to_quat(rotations: FloatArray) -> FloatArray:
    """(N, 3, 3) rotation matrices -> (N, 4) unit quaternions (x, y, z, w)."""
    return np.asarray(Rotation.from_matrix(rotations).as_quat(), dtype=np.float64)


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
    return np.asarray(Rotation.from_matrix(rotations).magnitude(), dtype=np.float64)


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
