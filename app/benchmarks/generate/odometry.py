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

Ground truth `T_WL_C` is the true camera pose in the session's lidar map frame W_L with lidar-SLAM
like errors: white plus slowly correlated position noise (≈5 cm total in the plane, 0.5 cm in z)
and heading noise (σ ≈ 0.22°, under 1°), tiny roll/pitch noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from app.benchmarks.generate.motion import CONTROL_RATE_HZ, DT_S, Motion
from app.scoring.geometry import rot_z, se3_from_rt, se3_inverse

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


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


def lidar_groundtruth(T_WC_true: FloatArray, rate_hz: float, rng: np.random.Generator) -> FloatArray:
    """(N, 4, 4) true camera poses perturbed like a 2-D lidar SLAM reference (world-frame errors)."""
    n = len(T_WC_true)
    tau = 5.0 * rate_hz  # 5 s correlation time
    dxy = rng.normal(0.0, 0.02, (n, 2)) + gauss_markov(rng, n, 0.03, tau, 2)
    dz = rng.normal(0.0, 0.005, n)
    dyaw = np.radians(rng.normal(0.0, 0.1, n) + gauss_markov(rng, n, 0.2, tau, 1)[:, 0])
    droll, dpitch = np.radians(rng.normal(0.0, 0.05, (2, n)))
    R_err = small_rotations(droll, dpitch, dyaw)
    out = T_WC_true.copy()
    out[:, :3, :3] = R_err @ T_WC_true[:, :3, :3]
    out[:, :2, 3] += dxy
    out[:, 2, 3] += dz
    return out
