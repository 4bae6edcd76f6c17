"""The authors' yaw, tf's quaternion convention and the odometry covariance model (§4.8 steps 5–6)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.scoring.geometry import rot_z
from app.scoring.placerec_model import (
    DriftModel,
    authors_yaw,
    authors_yaw_of_matrix,
    interval_covariances,
    reference_steps,
    tf_quaternion_from_matrix,
)

A, B = 0.03, 0.01


def _cov(
    t_s: list[float], p: np.ndarray, yaw: np.ndarray, start: tuple[float, int], end: tuple[float, int]
) -> np.ndarray:
    """Sigma_odom between two times; the start/end poses are given as reference sample indices
    to interpolate between (the tests pick times whose poses are easy to state)."""
    t = np.round(np.asarray(t_s) * 1e9).astype(np.int64)
    R = rot_z(np.asarray(yaw, dtype=np.float64))
    steps = reference_steps(p, R, DriftModel())
    return interval_covariances(
        t,
        p,
        R,
        steps,
        np.array([round(start[0] * 1e9)], dtype=np.int64),
        p[[start[1]]],
        R[[start[1]]],
        np.array([round(end[0] * 1e9)], dtype=np.int64),
        p[[end[1]]],
        R[[end[1]]],
        DriftModel(),
    )[0]


def test_three_straight_one_metre_steps_give_the_designs_covariance() -> None:
    # Each step is (dx, dy, dth) = (1, 0, 0) at heading 0: Q = diag(a^2, 0, (4.01 a)^2), W = I,
    # F = [[1,0,0],[0,1,1],[0,0,1]] (v = (0, dx)). Unrolled, P = sum_i Phi(u_i) Q Phi(u_i)^T with
    # u_i = (0, steps after i) = (0, 2), (0, 1), (0, 0): P_xx = 3 a^2, P_yy = (4 + 1 + 0) q,
    # P_yth = (2 + 1 + 0) q, P_thth = 3 q with q = (4.01 a)^2 = 0.01447209.
    p = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    P = _cov([0, 1, 2, 3], p, np.zeros(4), (0, 0), (3, 3))
    q = (4.01 * A) ** 2
    expected = np.array([[3 * A * A, 0, 0], [0, 5 * q, 3 * q], [0, 3 * q, 3 * q]])
    assert np.allclose(P, expected, rtol=1e-14, atol=1e-18)
    design = [[0.0027, 0, 0], [0, 0.07236045, 0.04341627], [0, 0.04341627, 0.04341627]]
    assert np.allclose(P, design, atol=1e-8)


def _recurrence(poses: list[tuple[np.ndarray, float]]) -> np.ndarray:
    """P <- F P F^T + W Q W^T step by step for planar poses (position, yaw)."""
    P = np.zeros((3, 3))
    for (p0, th0), (p1, th1) in itertools.pairwise(poses):
        c, s = math.cos(th0), math.sin(th0)
        d = np.array([[c, s], [-s, c]]) @ (p1[:2] - p0[:2])
        dx, dy, dth = d[0], d[1], math.remainder(th1 - th0, 2 * math.pi)
        Q = np.array(
            [
                [A * A * dx * dx + (A / 4) ** 2 * dth * dth, 0, 2 * A * A * dth * dx],
                [0, B * B * dy * dy, 0],
                [2 * A * A * dth * dx, 0, A * A * dth * dth + (4.01 * A) ** 2 * dx * dx],
            ]
        )
        F = np.array([[1, 0, -s * dx - c * dy], [0, 1, c * dx - s * dy], [0, 0, 1]])
        W = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        P = F @ P @ F.T + W @ Q @ W.T
    return P


@pytest.mark.parametrize("seed", range(6))
def test_closed_form_equals_the_step_by_step_recurrence_on_turning_paths(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 40
    yaw = np.cumsum(rng.normal(0, 0.3, n))
    yaw = np.remainder(yaw + np.pi, 2 * np.pi) - np.pi
    p = np.column_stack([np.cumsum(rng.normal(0.5, 0.4, n)), np.cumsum(rng.normal(0, 0.4, n)), np.zeros(n)])
    a, k = sorted(rng.choice(n, 2, replace=False))
    P = _cov(list(range(n)), p, yaw, (a, a), (k, k))
    expected = _recurrence([(p[i], yaw[i]) for i in range(a, k + 1)])
    assert np.allclose(P, expected, rtol=1e-12, atol=1e-15)


def test_pose_list_includes_interpolated_ends_only_when_they_are_not_stamps() -> None:
    # Straight line, heading 0, samples every metre. From t = 0.5 to t = 2.5 the list is
    # ref(0.5), s1, s2, ref(2.5): steps 0.5, 1, 0.5 m. From 1 to 2 (stamps): s1, s2 only.
    # From 1.2 to 1.7 (one sample interval): ref(1.2), ref(1.7).
    p = np.array([[float(i), 0, 0] for i in range(4)])
    t = np.arange(4) * 1_000_000_000
    R = rot_z(np.zeros(4))
    steps = reference_steps(p, R, DriftModel())
    start_t = np.array([500_000_000, 1_000_000_000, 1_200_000_000], dtype=np.int64)
    end_t = np.array([2_500_000_000, 2_000_000_000, 1_700_000_000], dtype=np.int64)
    start_p = np.array([[0.5, 0, 0], [1.0, 0, 0], [1.2, 0, 0]])
    end_p = np.array([[2.5, 0, 0], [2.0, 0, 0], [1.7, 0, 0]])
    Rs = rot_z(np.zeros(3))
    P = interval_covariances(t, p, R, steps, start_t, start_p, Rs, end_t, end_p, Rs, DriftModel())

    def straight(lengths: list[float]) -> np.ndarray:
        xs = np.concatenate([[0.0], np.cumsum(lengths)])
        return _recurrence([(np.array([x, 0.0, 0.0]), 0.0) for x in xs])

    assert np.allclose(P[0], straight([0.5, 1, 0.5]), rtol=1e-13, atol=1e-18)
    assert np.allclose(P[1], straight([1.0]), rtol=1e-13, atol=1e-18)
    assert np.allclose(P[2], straight([0.5]), rtol=1e-13, atol=1e-18)
    assert not np.allclose(P[0], straight([0.5, 1, 1, 0.5]), rtol=1e-3)  # the test can tell


def test_no_motion_gives_zero_covariance() -> None:
    p = np.zeros((3, 3))
    P = _cov([0, 1, 2], p, np.zeros(3), (0, 0), (2, 2))
    assert np.array_equal(P, np.zeros((3, 3)))


def test_authors_yaw_is_the_heading_for_planar_rotations() -> None:
    yaw = np.linspace(-np.pi + 1e-9, np.pi, 101)
    q = Rotation.from_euler("z", yaw[:, None]).as_quat()
    # 2 acos(q_w) is only sqrt(eps) ~ 1e-8 accurate near zero angle: that is the authors' definition.
    assert np.allclose(authors_yaw(q), yaw, atol=3e-8)
    assert np.allclose(authors_yaw(-q), yaw, atol=3e-8)  # sign of q does not matter when q_z != 0
    assert np.allclose(authors_yaw(q[np.abs(yaw) > 0.1]), yaw[np.abs(yaw) > 0.1], atol=1e-13)


def test_authors_yaw_is_the_signed_full_angle_for_tilted_rotations() -> None:
    # 30 deg about the axis (1, 0, 1)/sqrt 2: atan2 yaw would differ; the authors take +30 deg.
    rotvec = np.radians(30) * np.array([[1.0, 0.0, 1.0]]) / math.sqrt(2)
    q = Rotation.from_rotvec(rotvec).as_quat()
    assert authors_yaw(q)[0] == pytest.approx(math.radians(30), abs=1e-12)
    q_neg = Rotation.from_rotvec(-rotvec).as_quat()
    assert authors_yaw(q_neg)[0] == pytest.approx(-math.radians(30), abs=1e-12)
    # unnormalised input is normalised first
    assert authors_yaw(3.0 * q)[0] == pytest.approx(math.radians(30), abs=1e-12)


def test_tf_quaternion_convention() -> None:
    rng = np.random.default_rng(0)
    rot = Rotation.random(500, random_state=rng)
    R = rot.as_matrix()
    q = tf_quaternion_from_matrix(R)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert np.allclose(Rotation.from_quat(q).as_matrix(), R, atol=1e-12)
    trace = np.trace(R, axis1=1, axis2=2)
    assert (q[trace > 0, 3] > 0).all()
    # otherwise the component of the largest diagonal entry is positive
    others = np.flatnonzero(trace <= 0)
    largest = np.argmax(np.diagonal(R[others], axis1=1, axis2=2), axis=1)
    assert (q[others, largest] > 0).all()
    # 180 deg about x: trace -1, x component positive; yaw is pi (q_z = 0, w = 0)
    half_turn = np.diag([1.0, -1.0, -1.0])[None]
    assert np.allclose(tf_quaternion_from_matrix(half_turn), [[1.0, 0.0, 0.0, 0.0]])
    assert authors_yaw_of_matrix(half_turn)[0] == pytest.approx(math.pi)
