"""Property tests (hypothesis): after alignment, errors do not depend on where the estimate sits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from app.scoring.evaluation import TrajectoryEvaluation, evaluate_trajectory
from app.scoring.options import EvaluationOptions
from app.scoring.trajectory import Trajectory
from tests.scoring.trajgen import estimate_of, ground_truth

GT = ground_truth(400, seed=21)
EST = estimate_of(GT, seed=22, noise_m=0.08, noise_rad=0.02)

angles = st.floats(-np.pi, np.pi, allow_nan=False)
offsets = st.floats(-1e3, 1e3, allow_nan=False)


def moved(est: Trajectory, rotvec: np.ndarray, t: np.ndarray, scale: float = 1.0) -> Trajectory:
    R = Rotation.from_rotvec(rotvec)
    p = scale * R.apply(np.array(est.positions)) + t
    q = (R * Rotation.from_quat(np.array(est.quat_xyzw))).as_quat()
    return Trajectory.create(est.t_ns, p, q)


def numbers(e: TrajectoryEvaluation) -> list[float]:
    return [
        e.ate_trans.rmse,
        e.ate_trans.max,
        e.ate_rot_deg.rmse,
        e.rpe.trans.rmse,
        e.rpe.rot_deg.rmse,
        e.drift.t_err_pct or 0.0,
        e.drift.r_err_deg_per_m or 0.0,
    ]


BASE = {
    align: numbers(evaluate_trajectory(GT, EST, EvaluationOptions(align=align)))
    for align in ("se3", "sim3", "posyaw")
}


@settings(max_examples=40, deadline=None)
@given(st.tuples(angles, angles, angles), st.tuples(offsets, offsets, offsets))
def test_se3_errors_are_invariant_to_a_rigid_transform_of_the_estimate(
    rv: tuple[float, float, float], t: tuple[float, float, float]
) -> None:
    est = moved(EST, np.array(rv), np.array(t))
    got = numbers(evaluate_trajectory(GT, est, EvaluationOptions(align="se3")))
    np.testing.assert_allclose(got, BASE["se3"], rtol=1e-8, atol=1e-10)


@settings(max_examples=30, deadline=None)
@given(st.tuples(angles, angles, angles), st.tuples(offsets, offsets, offsets), st.floats(0.05, 20.0))
def test_sim3_errors_are_invariant_to_a_similarity_of_the_estimate(
    rv: tuple[float, float, float], t: tuple[float, float, float], scale: float
) -> None:
    est = moved(EST, np.array(rv), np.array(t), scale)
    got = numbers(evaluate_trajectory(GT, est, EvaluationOptions(align="sim3")))
    np.testing.assert_allclose(got, BASE["sim3"], rtol=1e-8, atol=1e-10)


@settings(max_examples=30, deadline=None)
@given(angles, st.tuples(offsets, offsets, offsets))
def test_posyaw_errors_are_invariant_to_yaw_and_translation(
    yaw: float, t: tuple[float, float, float]
) -> None:
    est = moved(EST, np.array([0.0, 0.0, yaw]), np.array(t))
    got = numbers(evaluate_trajectory(GT, est, EvaluationOptions(align="posyaw")))
    np.testing.assert_allclose(got, BASE["posyaw"], rtol=1e-8, atol=1e-10)


def test_posyaw_is_not_invariant_to_a_tilt() -> None:
    # The property above is not vacuous: a roll of the estimate shows up under posyaw.
    tilted = moved(EST, np.array([0.2, 0.0, 0.0]), np.zeros(3))
    got = numbers(evaluate_trajectory(GT, tilted, EvaluationOptions(align="posyaw")))
    assert got[0] > 1.5 * BASE["posyaw"][0]


@settings(max_examples=30, deadline=None)
@given(st.integers(-(10**9), 10**9))
def test_a_common_time_shift_changes_nothing(shift_ns: int) -> None:
    gt = Trajectory.create(GT.t_ns + shift_ns, GT.positions, GT.quat_xyzw)
    est = Trajectory.create(EST.t_ns + shift_ns, EST.positions, EST.quat_xyzw)
    got = numbers(evaluate_trajectory(gt, est, EvaluationOptions(align="se3")))
    assert got == pytest.approx(BASE["se3"], rel=1e-12, abs=1e-14)
