"""SE(3) interpolation at query times: exact samples, linear + shortest-path slerp, range limits."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from app.scoring.interpolation import interpolate_se3, slerp_shortest


def _samples() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.array([1_000_000_000, 2_000_000_000, 4_000_000_000], dtype=np.int64)
    p = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [3.0, 2.0, -1.0]])
    euler = [[0.0, 0.0, 0.0], [90.0, 0.0, 0.0], [90.0, 30.0, 10.0]]
    q = Rotation.from_euler("zyx", euler, degrees=True).as_quat()
    return t, p, q


def test_query_at_a_stamp_returns_the_sample_bit_for_bit() -> None:
    t, p, q = _samples()
    R = Rotation.from_quat(q).as_matrix()
    out = interpolate_se3(t, p, q, t.copy(), rotations=R)
    assert out.valid.all() and out.exact.all()
    assert np.array_equal(out.positions, p)
    assert np.array_equal(out.quat_xyzw, q)
    assert np.array_equal(out.rotations, R)
    assert out.index.tolist() == [0, 1, 2]


def test_midpoint_is_linear_in_position_and_halves_the_rotation() -> None:
    t, p, q = _samples()
    out = interpolate_se3(t, p, q, np.array([1_500_000_000, 1_250_000_000], dtype=np.int64))
    assert np.allclose(out.positions, [[0.5, 1.0, 1.5], [0.25, 0.5, 0.75]], atol=1e-15)
    yaw = Rotation.from_matrix(out.rotations).as_euler("zyx", degrees=True)[:, 0]
    assert np.allclose(yaw, [45.0, 22.5], atol=1e-12)
    assert not out.exact.any()
    assert out.index.tolist() == [0, 0]


def test_slerp_takes_the_short_way_whatever_the_quaternion_sign() -> None:
    t, p, q = _samples()
    flipped = q.copy()
    flipped[1] *= -1.0
    query = np.array([1_500_000_000, 3_000_000_000], dtype=np.int64)
    a = interpolate_se3(t, p, q, query)
    b = interpolate_se3(t, p, flipped, query)
    assert np.allclose(a.rotations, b.rotations, atol=1e-15)


def test_slerp_matches_scipy_on_random_pairs() -> None:
    rng = np.random.default_rng(3)
    r0, r1 = Rotation.random(200, random_state=rng), Rotation.random(200, random_state=rng)
    ratio = rng.uniform(0.0, 1.0, 200)
    ours = Rotation.from_quat(slerp_shortest(r0.as_quat(), r1.as_quat(), ratio)).as_matrix()
    for i in range(0, 200, 17):
        ref = Slerp([0.0, 1.0], Rotation.concatenate([r0[i], r1[i]]))([ratio[i]]).as_matrix()[0]
        assert np.allclose(ours[i], ref, atol=1e-12)


def test_identical_quaternions_interpolate_to_themselves() -> None:
    q = np.array([[0.0, 0.0, np.sin(0.3), np.cos(0.3)]])
    out = slerp_shortest(q, q.copy(), np.array([0.37]))
    assert np.allclose(out, q, atol=1e-16)


def test_outside_the_range_has_no_pose_and_the_ends_are_inclusive() -> None:
    t, p, q = _samples()
    query = np.array([999_999_999, 1_000_000_000, 4_000_000_000, 4_000_000_001], dtype=np.int64)
    out = interpolate_se3(t, p, q, query)
    assert out.valid.tolist() == [False, True, True, False]
    assert np.isnan(out.positions[[0, 3]]).all() and np.isnan(out.rotations[[0, 3]]).all()
    assert out.index.tolist() == [-1, 0, 2, -1]
    assert np.array_equal(out.positions[2], p[2])


def test_ratio_uses_exact_nanoseconds_far_from_the_epoch() -> None:
    # At 1.7e18 ns a float64 second value has ~0.2 us resolution; the ratio must still be exact.
    base = 1_700_000_000_000_000_000
    t = np.array([base, base + 3], dtype=np.int64)
    p = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    q = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    out = interpolate_se3(t, p, q, np.array([base + 1, base + 2], dtype=np.int64))
    assert out.positions[:, 0].tolist() == [1.0, 2.0]


def test_empty_inputs() -> None:
    t, p, q = _samples()
    out = interpolate_se3(t, p, q, np.zeros(0, dtype=np.int64))
    assert out.positions.shape == (0, 3) and out.valid.shape == (0,)
    none = interpolate_se3(t[:0], p[:0], q[:0], t)
    assert not none.valid.any()
