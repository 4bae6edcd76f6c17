"""Alignment (DESIGN.md §4.3): known transforms recovered, evo's Umeyama reproduced, posyaw only
ever rotates about z, degenerate inputs are AlignmentErrors."""

from __future__ import annotations

import numpy as np
import pytest
from evo.core.geometry import umeyama_alignment
from scipy.spatial.transform import Rotation

from app.scoring.alignment import NEAR_COLLINEAR_RATIO, POSYAW_MAX_TILT_DEG, fit_alignment, z_tilt_deg
from app.scoring.errors import AlignmentError
from app.scoring.evaluation import evaluate_trajectory
from app.scoring.options import EvaluationOptions
from tests.scoring.trajgen import estimate_of, ground_truth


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


# --- posyaw needs gravity-aligned frames ------------------------------------------------------


def tilted_world(traj_seed: int, euler_xyz_deg: tuple[float, float, float]) -> tuple[np.ndarray, ...]:
    """Reference poses and the same poses expressed in a world rotated by the given angles (the
    estimate's world), as (N, 3) positions and (N, 4) quaternions."""
    gt = ground_truth(400, seed=traj_seed)
    W = Rotation.from_euler("xyz", euler_xyz_deg, degrees=True)
    est_p = W.apply(np.array(gt.positions))
    est_q = (W * Rotation.from_quat(np.array(gt.quat_xyzw))).as_quat()
    return np.array(gt.positions), np.array(gt.quat_xyzw), est_p, est_q


def test_z_tilt_is_the_angle_between_body_z_axes_and_exact_for_tiny_angles() -> None:
    ref_q = Rotation.from_rotvec(np.outer([0.0, 1.0, 2.0], [0.0, 0.0, 1.0])).as_quat()
    for angle in (1e-7, 0.3, np.pi / 2, 3.0):
        est_q = (Rotation.from_euler("x", angle) * Rotation.from_quat(ref_q)).as_quat()
        tilt = z_tilt_deg(np.eye(3), ref_q, est_q)
        np.testing.assert_allclose(tilt, np.degrees(angle), rtol=1e-9)
        # the alignment rotation is applied to the estimate's axes: undoing the tilt gives 0
        undo = Rotation.from_euler("x", -angle).as_matrix()
        np.testing.assert_allclose(z_tilt_deg(undo, ref_q, est_q), 0.0, atol=1e-6)


def test_posyaw_on_an_estimate_in_a_z_forward_camera_world_is_an_alignment_error() -> None:
    # VO in its first camera frame: the world is the reference's rotated by 90° about x
    ref_p, ref_q, est_p, est_q = tilted_world(11, (90.0, 0.0, 0.0))
    with pytest.raises(AlignmentError) as info:
        fit_alignment("posyaw", ref_p, est_p, ref_q, est_q)
    message = str(info.value)
    assert message.startswith("posyaw needs gravity-aligned frames: the estimate's z axis is tilted")
    assert "median 90.0°" in message
    assert message.endswith("express the estimate in a z-up world or use --align se3")
    # se3 is the remedy it names: it recovers the rotation and zeroes the tilt
    se3 = fit_alignment("se3", ref_p, est_p, ref_q, est_q)
    assert se3.z_tilt_median_deg == pytest.approx(0.0, abs=1e-6)


def test_evaluate_trajectory_refuses_posyaw_on_a_tilted_world_but_scores_se3() -> None:
    gt = ground_truth(600, seed=12)
    vo = estimate_of(gt, seed=13, displacement=((np.pi / 2, 0.0, 0.0), (1.0, 2.0, 3.0)))
    with pytest.raises(AlignmentError, match="posyaw needs gravity-aligned frames"):
        evaluate_trajectory(gt, vo)
    result = evaluate_trajectory(gt, vo, EvaluationOptions(align="se3"))
    assert result.ate_trans.rmse < 0.1  # 5 cm noise per axis
    assert result.alignment.z_tilt_median_deg is not None and result.alignment.z_tilt_median_deg < 3.0


@pytest.mark.parametrize("tilt_deg", [POSYAW_MAX_TILT_DEG - 2.0, POSYAW_MAX_TILT_DEG + 2.0])
def test_posyaw_tilt_limit_is_the_named_threshold(tilt_deg: float) -> None:
    # the world is pitched by tilt_deg; body axes have ~2° roll/pitch of their own, hence abs=0.05
    ref_p, ref_q, est_p, est_q = tilted_world(14, (0.0, tilt_deg, 40.0))
    if tilt_deg > POSYAW_MAX_TILT_DEG:
        with pytest.raises(AlignmentError, match="tilted by a median ") as info:
            fit_alignment("posyaw", ref_p, est_p, ref_q, est_q)
        reported = float(str(info.value).split("median ")[1].split("°")[0])
        assert reported == pytest.approx(tilt_deg, abs=0.05)
    else:
        result = fit_alignment("posyaw", ref_p, est_p, ref_q, est_q)
        assert result.z_tilt_median_deg == pytest.approx(tilt_deg, abs=0.05)


def test_posyaw_accepts_planar_data_and_moderate_pitch_drift() -> None:
    gt = ground_truth(500, seed=15)
    planar = fit_alignment("posyaw", gt.positions, gt.positions + 1.0, gt.quat_xyzw, gt.quat_xyzw)
    assert planar.z_tilt_median_deg == pytest.approx(0.0, abs=1e-9)
    # the estimate's pitch drifts linearly from 0 to 5° (positions as the reference)
    drift = Rotation.from_rotvec(np.outer(np.radians(np.linspace(0.0, 5.0, len(gt))), [0.0, 1.0, 0.0]))
    est_q = (drift * Rotation.from_quat(np.array(gt.quat_xyzw))).as_quat()
    result = fit_alignment("posyaw", gt.positions, gt.positions, gt.quat_xyzw, est_q)
    assert result.z_tilt_median_deg == pytest.approx(2.5, abs=0.01)
    np.testing.assert_allclose(result.rotation, np.eye(3), atol=1e-12)


# --- nearly collinear positions (se3 / sim3) ---------------------------------------------------


def corridor(n: int = 200, noise_m: float = 0.05, seed: int = 16) -> np.ndarray:
    """A straight 20 m corridor along x with Gaussian noise of `noise_m` across it (y, z)."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 20.0, n)
    return np.stack([x, rng.normal(0.0, noise_m, n), rng.normal(0.0, noise_m, n)], axis=1)


@pytest.mark.parametrize("method", ["se3", "sim3"])
@pytest.mark.parametrize("noise_m", [0.0, 0.01, 0.05])
def test_a_straight_corridor_with_centimetre_noise_is_nearly_collinear(method: str, noise_m: float) -> None:
    est = corridor(noise_m=noise_m)
    ref = corridor(noise_m=noise_m, seed=17)
    with pytest.raises(AlignmentError) as info:
        fit_alignment(method, ref, est)
    message = str(info.value)
    assert f"{method} alignment undefined: estimate positions are (nearly) collinear" in message
    assert f"(needs >= {NEAR_COLLINEAR_RATIO:.0%})" in message and "use --align posyaw" in message
    # the ratio it names is the std across / along the corridor (std along: 20 / sqrt(12) m)
    ratio = float(message.split("spread across the main direction ")[1].split("%")[0]) / 100
    assert ratio == pytest.approx(noise_m / (20 / np.sqrt(12)), rel=0.1, abs=1e-4)
    # posyaw still scores it
    fit_alignment("posyaw", ref, est)


@pytest.mark.parametrize("method", ["se3", "sim3"])
def test_a_corridor_loop_and_a_random_cloud_are_not_collinear(method: str) -> None:
    # out along y = 0 and back along y = 1 m, 5 cm noise: spread across / along ≈ 8.7 %
    out, back = corridor(100), corridor(100, seed=18)[::-1] + np.array([0.0, 1.0, 0.0])
    loop = np.concatenate([out, back])
    R = Rotation.from_euler("xyz", [3.0, -2.0, 50.0], degrees=True)
    result = fit_alignment(method, loop, R.inv().apply(loop - [1.0, 2.0, 0.0]))
    np.testing.assert_allclose(result.rotation, R.as_matrix(), atol=1e-12)
    fit_alignment(method, cloud(30, 3), cloud(30, 4))


def test_posyaw_tilt_check_does_not_depend_on_the_body_convention() -> None:
    # Camera poses (z forward, y down) driving along x; the estimate's world is the reference's
    # tilted by 90° about x, the direction of travel: the forward axes stay parallel, so comparing
    # body z axes would see ~0°, while the worlds differ by 90°.
    n = 200
    ref_p = np.stack([np.linspace(0.0, 20.0, n), np.sin(np.linspace(0.0, 6.0, n)), np.zeros(n)], axis=1)
    cam = Rotation.from_matrix([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # columns: x, y, z
    ref_q = (Rotation.from_rotvec(np.outer(np.linspace(-0.1, 0.1, n), [0.0, 0.0, 1.0])) * cam).as_quat()
    W = Rotation.from_euler("x", 90.0, degrees=True)
    est_p, est_q = W.apply(ref_p), (W * Rotation.from_quat(ref_q)).as_quat()
    tilt = z_tilt_deg(np.eye(3), ref_q, est_q)
    np.testing.assert_allclose(tilt, 90.0, atol=1e-9)
    with pytest.raises(AlignmentError, match=r"tilted by a median 90\.0°"):
        fit_alignment("posyaw", ref_p, est_p, ref_q, est_q)
    # the same data in a gravity-aligned estimate world passes with 0°
    assert fit_alignment("posyaw", ref_p, ref_p + 1.0, ref_q, ref_q).z_tilt_median_deg == pytest.approx(
        0, abs=1e-9
    )
