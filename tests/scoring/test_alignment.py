"""Alignment (DESIGN.md §4.3): known transforms recovered, evo's Umeyama reproduced, posyaw only
ever rotates about z, degenerate inputs are AlignmentErrors."""

from __future__ import annotations

import numpy as np
import pytest
from evo.core.geometry import umeyama_alignment
from scipy.spatial.transform import Rotation

from app.scoring.alignment import fit_alignment
from app.scoring.errors import AlignmentError
from tests.scoring.trajgen import ground_truth


def cloud(n: int = 50, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, 3.0, (n, 3))


@pytest.mark.parametrize("with_scale", [False, True])
def test_umeyama_equals_evo(with_scale: bool) -> None:
    rng = np.random.default_rng(4)
    ref = cloud(200, 1)
    est = Rotation.from_rotvec([0.3, -0.5, 1.2]).apply(ref) * 0.7 + [1, 2, 3] + rng.normal(0, 0.1, (200, 3))
    result = fit_alignment("sim3" if with_scale else "se3", ref, est)
    r, t, c = umeyama_alignment(est.T, ref.T, with_scale)
    np.testing.assert_allclose(result.rotation, r, rtol=0, atol=1e-13)
    np.testing.assert_allclose(result.translation, t, rtol=1e-12, atol=1e-12)
    assert result.scale == pytest.approx(c, rel=1e-12)


def test_sim3_recovers_a_known_similarity_exactly() -> None:
    ref = cloud()
    R = Rotation.from_euler("xyz", [10, -20, 130], degrees=True)
    est = R.inv().apply(ref - [4.0, -1.0, 2.0]) / 2.5  # ref = 2.5 R est + t
    result = fit_alignment("sim3", ref, est)
    assert result.scale == pytest.approx(2.5, rel=1e-12)
    np.testing.assert_allclose(result.rotation, R.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(result.translation, [4.0, -1.0, 2.0], atol=1e-11)
    p, _ = result.apply(est, np.tile([0.0, 0.0, 0.0, 1.0], (est.shape[0], 1)))
    np.testing.assert_allclose(p, ref, atol=1e-11)


def test_se3_reflection_is_fixed_to_a_proper_rotation() -> None:
    ref = cloud(30, 2)
    mirrored = ref * np.array([1.0, 1.0, -1.0])
    result = fit_alignment("se3", ref, mirrored)
    assert np.linalg.det(result.rotation) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("yaw_deg", [0.0, 37.0, -150.0, 179.9])
def test_posyaw_recovers_known_yaw_and_translation_exactly(yaw_deg: float) -> None:
    ref = np.array(ground_truth(400, seed=3).positions)
    R = Rotation.from_euler("z", yaw_deg, degrees=True)
    t = np.array([12.0, -7.5, 0.4])
    est = R.inv().apply(ref - t)  # ref = R est + t
    result = fit_alignment("posyaw", ref, est)
    np.testing.assert_allclose(result.rotation, R.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(result.translation, t, atol=1e-10)
    assert result.scale == 1.0


def test_posyaw_never_rotates_about_x_or_y() -> None:
    # A tilted estimate: se3 would tilt it back, posyaw must not (gravity is known).
    ref = np.array(ground_truth(400, seed=4).positions)
    est = Rotation.from_euler("xyz", [5.0, -3.0, 60.0], degrees=True).apply(ref)
    result = fit_alignment("posyaw", ref, est)
    np.testing.assert_array_equal(result.rotation[2], [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(result.rotation[:, 2], [0.0, 0.0, 1.0])
    tilted = fit_alignment("se3", ref, est)
    assert abs(tilted.rotation[2, 2] - 1.0) > 1e-3


def test_posyaw_yaw_is_the_least_squares_optimum() -> None:
    rng = np.random.default_rng(9)
    ref = np.array(ground_truth(300, seed=5).positions)
    est = Rotation.from_euler("z", 25, degrees=True).apply(ref) + rng.normal(0, 0.3, ref.shape)
    result = fit_alignment("posyaw", ref, est)
    yaw = np.arctan2(result.rotation[1, 0], result.rotation[0, 0])

    def cost(theta: float) -> float:
        R = Rotation.from_euler("z", theta).as_matrix()
        t = ref.mean(axis=0) - R @ est.mean(axis=0)
        return float(np.sum((ref - (est @ R.T + t)) ** 2))

    for step in (1e-4, -1e-4):
        assert cost(yaw) < cost(yaw + step)


def test_origin_makes_the_first_poses_coincide() -> None:
    traj = ground_truth(50, seed=6)
    R0 = Rotation.from_euler("xyz", [0.2, 0.1, -1.0])
    est_p = R0.apply(np.array(traj.positions)) + np.array([5.0, 5.0, 5.0])
    est_q = (R0 * Rotation.from_quat(np.array(traj.quat_xyzw))).as_quat()
    result = fit_alignment("origin", traj.positions, est_p, traj.quat_xyzw, est_q)
    p, q = result.apply(est_p, est_q)
    np.testing.assert_allclose(p[0], traj.positions[0], atol=1e-12)
    assert abs(np.dot(q[0], traj.quat_xyzw[0])) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(p, traj.positions, atol=1e-10)  # rigid displacement: all coincide


def test_none_is_the_identity() -> None:
    result = fit_alignment("none", cloud(), cloud(seed=1))
    np.testing.assert_array_equal(result.rotation, np.eye(3))
    np.testing.assert_array_equal(result.translation, np.zeros(3))
    assert result.scale == 1.0


@pytest.mark.parametrize("method", ["se3", "sim3", "posyaw"])
def test_fewer_than_three_poses_is_an_alignment_error(method: str) -> None:
    with pytest.raises(AlignmentError, match="at least 3 matched poses, got 2"):
        fit_alignment(method, cloud(2), cloud(2, 1))


@pytest.mark.parametrize("method", ["se3", "sim3"])
def test_collinear_positions_are_an_alignment_error(method: str) -> None:
    line = np.outer(np.linspace(0, 10, 20), [1.0, 2.0, 0.5])
    with pytest.raises(AlignmentError, match="collinear"):
        fit_alignment(method, line, line + 1.0)


@pytest.mark.parametrize("method", ["se3", "sim3", "posyaw"])
def test_zero_spread_is_an_alignment_error(method: str) -> None:
    still = np.tile([1.0, 2.0, 3.0], (10, 1))
    with pytest.raises(AlignmentError, match="zero spread"):
        fit_alignment(method, cloud(10), still)


def test_posyaw_on_vertical_motion_only_is_an_alignment_error() -> None:
    vertical = np.outer(np.arange(10.0), [0.0, 0.0, 1.0])
    with pytest.raises(AlignmentError, match="zero spread in x-y"):
        fit_alignment("posyaw", vertical, vertical)
