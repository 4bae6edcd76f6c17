"""The quaternion helpers the metrics use, against scipy's Rotation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.scoring import geometry as g

Q = Rotation.random(500, random_state=3).as_quat()
Q2 = Rotation.random(500, random_state=4).as_quat()
V = np.random.default_rng(5).normal(size=(500, 3))


def test_quat_multiply_and_rotate_match_scipy() -> None:
    expected = (Rotation.from_quat(Q) * Rotation.from_quat(Q2)).as_matrix()
    np.testing.assert_allclose(Rotation.from_quat(g.quat_multiply(Q, Q2)).as_matrix(), expected, atol=1e-14)
    np.testing.assert_allclose(g.quat_rotate(Q, V), Rotation.from_quat(Q).apply(V), atol=1e-13)
    cm = g.cm_quat_multiply(Q.T, Q2.T).T
    np.testing.assert_allclose(Rotation.from_quat(cm).as_matrix(), expected, atol=1e-14)
    np.testing.assert_allclose(g.cm_quat_rotate(Q.T, V.T).T, Rotation.from_quat(Q).apply(V), atol=1e-13)
    np.testing.assert_allclose(g.cm_quat_conjugate(Q.T).T, g.quat_conjugate(Q), atol=0)


def test_relative_angle_matches_scipy_and_is_accurate_for_tiny_angles() -> None:
    expected = (Rotation.from_quat(Q).inv() * Rotation.from_quat(Q2)).magnitude()
    np.testing.assert_allclose(g.cm_relative_angle_rad(Q.T, Q2.T), expected, rtol=1e-12)
    tiny = Rotation.from_quat(Q) * Rotation.from_rotvec(np.tile([1e-9, 0.0, 0.0], (500, 1)))
    np.testing.assert_allclose(g.cm_relative_angle_rad(Q.T, tiny.as_quat().T), 1e-9, rtol=1e-6)
    np.testing.assert_allclose(g.quat_angle_rad(Q), Rotation.from_quat(Q).magnitude(), rtol=1e-12)


@pytest.mark.parametrize("k", range(0, 500, 7))
def test_single_quaternion_matrix_round_trip(k: int) -> None:
    R = Rotation.from_quat(Q[k]).as_matrix()
    np.testing.assert_allclose(g.matrix_from_quat(Q[k]), R, atol=1e-15)
    q = g.quat_from_matrix(R)
    assert q[3] >= 0.0
    assert abs(float(q @ Q[k])) == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("angle", [0.0, np.pi, np.pi / 2])
@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
def test_quat_from_matrix_every_shepperd_branch(angle: float, axis: list[float]) -> None:
    rv = np.array(axis, dtype=float) / np.linalg.norm(axis) * angle
    R = Rotation.from_rotvec(rv).as_matrix()
    np.testing.assert_allclose(g.matrix_from_quat(g.quat_from_matrix(R)), R, atol=1e-15)
