"""Sensors of the simulated robot: wheel encoders → wheel odometry (paper §III-C), lidar ground truth.

Wheel odometry is made the way the paper describes it. The true wheel travel of the left and right
wheels follows from the motion (`v ∓ ω·b/2`); the encoders count ticks of the wheel rotation, which
differs from the ground travel through
- effective wheel radii off the nominal one (per session: common σ 0.5 %, left/right σ 0.02 %);
- an effective wheel base wider than the nominal one on the test floor (tyre scrub; +0.5…+1.5 %);
- slip in corners, a random fraction (σ 2 %) of each corner's differential travel;
- bumps (thresholds, cable covers) that make one wheel skip 3–20 ticks, about one per 50 m.
Cumulative counts are quantised to whole ticks and read at the encoder rate with arrival-time
jitter (the host stamps them). The device side integrates the tick increments with the nominal
geometry by the differential-drive model into planar V poses, interpolates them at image times,
lifts them to 3-D (z = 0, no roll/pitch) and moves them to the camera with T_VC:
`T_C(t0)C(t) = T_VC⁻¹ · T_V(t0)V(t) · T_VC`.

Ground truth `T_WL_C` is the true camera pose in the session's lidar map frame W_L with the errors
of scan matching against a lidar map (`lidar_groundtruth`). Those errors are locally smooth: a
scan matched against the same map from nearly the same place lands in nearly the same wrong place,
so the error changes with where the robot is, not with time. The model is a second-order
Gauss-Markov process (two cascaded first-order stages, correlation length `GT_CORRELATION_M` each)
indexed by the lidar's *progress* u — distance travelled by V plus `GT_TURN_M_PER_RAD` metres per
radian turned (a turn in place changes what the scanner sees) — with σ `GT_SIGMA_XY_M` per
horizontal axis (≈5 cm 2-D RMS), `GT_SIGMA_Z_M` in z, `GT_SIGMA_YAW_DEG` in heading and
`GT_SIGMA_TILT_DEG` in roll/pitch (well under 1° overall), plus white per-frame jitter of
`GT_JITTER_MOVING_M` while moving and `GT_JITTER_STILL_M` at rest. A second-order process has
smooth increments (frame-to-frame change ≈ σ·Δu/ℓ, about a millimetre at 1 m/s), so the reference
path length stays within a fraction of a percent of the true one; while the robot stands still u
does not advance and the reference stands still up to the sub-millimetre jitter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from app.benchmarks.generate.motion import CONTROL_RATE_HZ, DT_S, Motion
from app.scoring.geometry import rot_z, se3_from_rt, se3_inverse
from app.scoring.types import FloatArray, IntArray


@dataclass(frozen=True)
class WheelGeometry:
    """Nominal geometry the device uses to turn ticks into motion."""

    wheel_base_m: float
    wheel_radius_m: float
    ticks_per_revolution: int
    rate_hz: float


@dataclass(frozen=True, eq=False)
class EncoderLog:
    """Encoder readings: arrival times `t_s` (M,) s from session start, cumulative `left`/`right` ticks."""

    t_s: FloatArray
    left: IntArray
    right: IntArray


def simulate_encoders(motion: Motion, wheels: WheelGeometry, rng: np.random.Generator) -> EncoderLog:
    """Tick counts of both wheels, read at `wheels.rate_hz`, for the true `motion`."""
    b = wheels.wheel_base_m
    r = wheels.wheel_radius_m
    scrub = 1.0 + rng.uniform(0.005, 0.015)  # effective base wider than nominal
    # True radii / nominal: a common error (tyre wear, load) and a small left/right difference.
    radius_err = 1.0 + rng.normal(0.0, 0.005) + rng.normal(0.0, 0.0002, 2)
    # Per-corner slip: one random fraction per contiguous block of turning samples.
    turning = motion.turning
    run_start = turning & ~np.concatenate([[False], turning[:-1]])
    block = np.cumsum(run_start)
    slip_of_block = rng.normal(0.0, 0.02, int(block[-1]) + 1 if len(block) else 1)
    slip = np.where(turning, slip_of_block[block], 0.0)
    differential = motion.omega * DT_S * (b * scrub / 2.0) * (1.0 + slip)
    forward = motion.v * DT_S
    ground_left = forward - differential
    ground_right = forward + differential
    ticks_per_m = wheels.ticks_per_revolution / (2.0 * np.pi * r)
    left = np.cumsum(ground_left) * ticks_per_m / radius_err[0]
    right = np.cumsum(ground_right) * ticks_per_m / radius_err[1]
    # Bumps: one wheel skips a few ticks; from then on its count is offset.
    length = motion.length_m
    bumps = int(rng.poisson(length / 50.0))
    at = np.sort(rng.integers(0, max(len(left), 1), bumps))
    size = rng.integers(3, 21, bumps) * rng.choice([-1, 1], bumps)
    wheel = rng.integers(0, 2, bumps)
    offset_left = np.zeros(len(left))
    offset_right = np.zeros(len(right))
    np.add.at(offset_left, at[wheel == 0], size[wheel == 0])
    np.add.at(offset_right, at[wheel == 1], size[wheel == 1])
    left = left + np.cumsum(offset_left)
    right = right + np.cumsum(offset_right)
    # Cumulative tick counts at control sample ends, then read at the encoder rate.
    counts_left = np.concatenate([[0], np.floor(left).astype(np.int64)])
    counts_right = np.concatenate([[0], np.floor(right).astype(np.int64)])
    step = max(round(CONTROL_RATE_HZ / wheels.rate_hz), 1)
    index = np.arange(0, len(counts_left), step)
    delayed = index * DT_S + np.abs(rng.normal(0.0, 0.0015, len(index)))
    arrival = np.asarray(np.maximum.accumulate(delayed), dtype=np.float64)  # stamped in arrival order
    return EncoderLog(t_s=arrival, left=counts_left[index], right=counts_right[index])


def integrate_wheel_odometry(
    log: EncoderLog, wheels: WheelGeometry
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Differential-drive dead reckoning: planar (x, y, θ) of V at each reading, from the first."""
    metres_per_tick = 2.0 * np.pi * wheels.wheel_radius_m / wheels.ticks_per_revolution
    ds_left = np.diff(log.left).astype(np.float64) * metres_per_tick
    ds_right = np.diff(log.right).astype(np.float64) * metres_per_tick
    ds = 0.5 * (ds_left + ds_right)
    dtheta = (ds_right - ds_left) / wheels.wheel_base_m
    theta = np.concatenate([[0.0], np.cumsum(dtheta)])
    mid = theta[:-1] + 0.5 * dtheta
    x = np.concatenate([[0.0], np.cumsum(ds * np.cos(mid))])
    y = np.concatenate([[0.0], np.cumsum(ds * np.sin(mid))])
    return x, y, theta


def planar_to_se3(x: FloatArray, y: FloatArray, theta: FloatArray) -> FloatArray:
    """(N, 4, 4) poses with z = 0 and no roll/pitch from planar coordinates."""
    return se3_from_rt(rot_z(theta), np.stack([x, y, np.zeros_like(x)], axis=1))


def wheel_odometry_camera_poses(
    log: EncoderLog, wheels: WheelGeometry, T_VC: FloatArray, image_t_s: FloatArray
) -> FloatArray:
    """(N, 4, 4) `T_C(t0)C` at the image times, t0 = the first image (paper §III-C)."""
    x, y, theta = integrate_wheel_odometry(log, wheels)
    xi = np.interp(image_t_s, log.t_s, x)
    yi = np.interp(image_t_s, log.t_s, y)
    ti = np.interp(image_t_s, log.t_s, theta)
    T_OV = planar_to_se3(xi, yi, ti)  # V in the odometry frame O = V at the first reading
    T_V0_V = se3_inverse(T_OV[:1]) @ T_OV
    return se3_inverse(T_VC[None]) @ T_V0_V @ T_VC[None]


def gauss_markov(rng: np.random.Generator, n: int, sigma: float, tau_samples: float, dims: int) -> FloatArray:
    """(n, dims) stationary first-order Gauss-Markov noise with std `sigma`, correlation time τ."""
    a = np.exp(-1.0 / max(tau_samples, 1e-9))
    drive = rng.normal(0.0, sigma * np.sqrt(1.0 - a * a), (n, dims))
    drive[0] = rng.normal(0.0, sigma, dims)  # start in the stationary distribution
    out: FloatArray = lfilter([1.0], [1.0, -a], drive, axis=0)
    return out


def small_rotations(roll: FloatArray, pitch: FloatArray, yaw: FloatArray) -> FloatArray:
    """(N, 3, 3) R = Rz(yaw) Ry(pitch) Rx(roll), angles in radians."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    R = np.empty((len(roll), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = -sp, cp * sr, cp * cr
    return R


# Lidar ground-truth error model (see the module docstring).
GT_SIGMA_XY_M = 0.035  # per horizontal axis: 2-D RMS ≈ 5 cm
GT_SIGMA_Z_M = 0.005
GT_SIGMA_YAW_DEG = 0.15
GT_SIGMA_TILT_DEG = 0.03  # roll and pitch each
GT_CORRELATION_M = 2.5  # per stage; the cascade's error decorrelates over ≈ 2.7 ℓ ≈ 7 m of progress
GT_TURN_M_PER_RAD = 0.5  # progress of a turn in place (a 90° turn ≈ 0.8 m)
GT_GRID_M = 0.05  # progress step of the sampled process (interpolated linearly to the frames)
GT_JITTER_MOVING_M = 0.0015  # per axis, white, at full activity (scan motion distortion)
GT_JITTER_STILL_M = 0.00005  # per axis, white, at rest (repeated scans of a static scene agree)
GT_JITTER_DEG = 0.01  # heading, white, at full activity
GT_FULL_ACTIVITY_M_PER_S = 0.5  # progress rate from which the jitter is at its moving level


def lidar_progress(motion: Motion, t_s: FloatArray) -> FloatArray:
    """(N,) progress u (m) of the lidar at times `t_s` (s from start): distance + turning, non-decreasing.

    u advances by |v|·dt + `GT_TURN_M_PER_RAD`·|ω|·dt; it is exactly constant while the robot rests,
    so everything indexed by u (the ground-truth error) is too.
    """
    du = (np.abs(motion.v) + GT_TURN_M_PER_RAD * np.abs(motion.omega)) * DT_S
    u = np.concatenate([[0.0], np.cumsum(du)])
    out: FloatArray = np.interp(t_s, np.arange(len(u)) * DT_S, u)
    return out


def progress_activity(progress_m: FloatArray, rate_hz: float) -> FloatArray:
    """(N,) in [0, 1]: progress rate at each frame relative to `GT_FULL_ACTIVITY_M_PER_S` (0 at rest)."""
    if len(progress_m) < 2:
        return np.zeros(len(progress_m))
    rate = np.gradient(progress_m) * rate_hz  # m/s, central differences
    out: FloatArray = np.clip(rate / GT_FULL_ACTIVITY_M_PER_S, 0.0, 1.0)
    return out


def smooth_process(
    rng: np.random.Generator, progress_m: FloatArray, sigma: float, length_m: float, dims: int
) -> FloatArray:
    """(N, dims) stationary second-order Gauss-Markov noise of std `sigma` indexed by `progress_m`.

    White noise on a grid of `GT_GRID_M` steps in u goes through two first-order stages
    x_k = a·x_{k-1} + e_k (a = exp(-step / `length_m`)); the cascade's stationary variance for unit
    e is (1 + a²) / (1 - a²)³, which scales it to `sigma`. A burn-in of 10 ℓ before u = 0 starts it in
    the stationary distribution. Values at the frames are interpolated linearly on the grid, so
    frames with equal u get exactly equal values.
    """
    a = float(np.exp(-GT_GRID_M / length_m))
    burn = int(np.ceil(10.0 * length_m / GT_GRID_M))
    count = int(np.ceil(float(progress_m.max()) / GT_GRID_M)) + 2 if len(progress_m) else 2
    white = rng.normal(0.0, 1.0, (burn + count, dims))
    once = lfilter([1.0], [1.0, -a], white, axis=0)
    twice = lfilter([1.0], [1.0, -a], once, axis=0)[burn:]
    twice *= sigma / np.sqrt((1.0 + a * a) / (1.0 - a * a) ** 3)
    grid = np.arange(count) * GT_GRID_M
    out: FloatArray = np.stack([np.interp(progress_m, grid, twice[:, d]) for d in range(dims)], axis=1)
    return out


def lidar_groundtruth(
    T_WC_true: FloatArray, progress_m: FloatArray, rate_hz: float, rng: np.random.Generator
) -> FloatArray:
    """(N, 4, 4) true camera poses with lidar scan-matching errors (world-frame, see module docstring).

    `T_WC_true` (N, 4, 4) true camera poses in W_L; `progress_m` (N,) the lidar's progress u at each
    frame (`lidar_progress`); `rate_hz` the frame rate. Position errors are added in W_L, rotation
    errors pre-multiply the orientation (about the camera's position).
    """
    n = len(T_WC_true)
    activity = progress_activity(progress_m, rate_hz)
    jitter = GT_JITTER_STILL_M + (GT_JITTER_MOVING_M - GT_JITTER_STILL_M) * activity
    smooth = smooth_process(rng, progress_m, 1.0, GT_CORRELATION_M, 6)
    white = rng.normal(0.0, 1.0, (n, 4))
    dxy = GT_SIGMA_XY_M * smooth[:, :2] + jitter[:, None] * white[:, :2]
    dz = GT_SIGMA_Z_M * smooth[:, 2] + jitter * white[:, 2]
    dyaw = np.radians(GT_SIGMA_YAW_DEG * smooth[:, 3] + GT_JITTER_DEG * activity * white[:, 3])
    droll, dpitch = np.radians(GT_SIGMA_TILT_DEG * smooth[:, 4:6].T)
    R_err = small_rotations(droll, dpitch, dyaw)
    out = T_WC_true.copy()
    out[:, :3, :3] = R_err @ T_WC_true[:, :3, :3]
    out[:, :2, 3] += dxy
    out[:, 2, 3] += dz
    return out
