"""The wheel odometry as place-recognition reference (DESIGN.md §4.8): `odometry.txt` holds
`T_C(t0)C` (z forward); `odometry_reference` re-expresses it in the pseudo-camera frame at t0
(`T_Cp0_C`, z up), the frame of the authors' encoder reference."""

from __future__ import annotations

from datetime import datetime

import numpy as np
import pytest

from app.benchmarks.generate import simulate_session
from app.benchmarks.generate.floorplan import FloorPlanShape, build_floor_plan
from app.benchmarks.generate.generator import SimulatedSession
from app.benchmarks.generate.presets import SessionPlan
from app.benchmarks.spec import Role, Split
from app.scoring.geometry import R_C_CP, T_C_CP
from app.scoring.placerec import evaluate_place_recognition, odometry_reference
from app.scoring.trajectory import Trajectory

S = 1_000_000_000


def simulate_test_session(name: str, length_m: float, seed: int) -> SimulatedSession:
    """One generated test session (image times, true T_FC in the z-up floor frame, odometry
    T_C(t0)C) on a small floor plan; about a second for 60 m."""
    location, stamp = name.split("/")
    plan = SessionPlan(
        name=name,
        location=location,
        start_time=datetime.strptime(stamp, "%Y-%m-%d_%H-%M-%S"),
        split=Split.TEST,
        role=Role.TEST,
        groundtruth=True,
        groundtruth_in_plots=False,
        length_m=length_m,
        duration_s=length_m / 0.8,
    )
    floor = build_floor_plan(FloorPlanShape(3, 2, (12.0, 9.0)), np.random.default_rng(seed))
    return simulate_session(plan, floor, seed)


@pytest.fixture(scope="module")
def session() -> SimulatedSession:
    return simulate_test_session("B2_F1/2018-09-21_14-46-46", 60.0, seed=3)


def test_the_first_camera_frame_becomes_a_forward_looking_camera_in_a_z_up_frame() -> None:
    # The camera at t0 is the identity in C(t0); in Cp(t0) its optical axis (z) is +x and its
    # image-down axis (y) is -z; a point 1 m ahead of it (z_C0 = 1) is 1 m along +x.
    odo = Trajectory.create(
        np.array([0, S], dtype=np.int64),
        np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
        np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]]),
    )
    ref = odometry_reference(odo)
    np.testing.assert_array_equal(ref.t_ns, odo.t_ns)
    np.testing.assert_allclose(ref.positions, [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(ref.rotations(), np.broadcast_to(R_C_CP.T, (2, 3, 3)), atol=1e-15)
    np.testing.assert_allclose(ref.rotations()[:, :, 2], [[1.0, 0.0, 0.0]] * 2, atol=1e-15)


def test_odometry_reference_is_t_c_cp_inverse_times_every_pose(session: SimulatedSession) -> None:
    odo = Trajectory.from_poses(session.t_ns, session.odometry)
    ref = odometry_reference(odo)
    expected = np.linalg.inv(T_C_CP)[None] @ session.odometry
    np.testing.assert_allclose(ref.poses(), expected, atol=1e-12)
    assert ref.path_length_m() == pytest.approx(odo.path_length_m(), rel=1e-12)
    assert len(odometry_reference(odo.subset(np.zeros(0, dtype=np.intp)))) == 0


def test_clean_localizations_pass_the_gravity_check_against_the_odometry(session: SimulatedSession) -> None:
    odo = Trajectory.from_poses(session.t_ns, session.odometry)
    idx = np.arange(0, session.t_ns.shape[0], 10)  # 1 Hz localizations, the true camera poses
    loc = Trajectory.from_poses(session.t_ns[idx], session.T_FC[idx])
    raw = evaluate_place_recognition(odo, loc, reference_is_ground_truth=False)
    assert raw.n_p == 77 and raw.n_gravity_failures == 77  # the defect: z forward is not gravity
    fixed = evaluate_place_recognition(odometry_reference(odo), loc, reference_is_ground_truth=False)
    assert fixed.n_gravity_failures == 0 and fixed.n_failed_pairs == 0
    assert fixed.n_fp == 0.0 and fixed.n_tp == 77.0
    assert fixed.chain.pairs.shape == (76, 2)
    assert fixed.length_m == pytest.approx(odo.path_length_m(), rel=1e-12)
