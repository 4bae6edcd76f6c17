"""Nominal calibration of the simulated robot (paper §III-A/C): RealSense ZR300 + BMI055 + encoders.

- T_VC (CAD drawing): camera on the front panel, 0.26 m ahead of the axle centre, 0.72 m above the
  ground, looking forward and pitched 3° down.
- Fisheye: 640 × 480 px, 166.5° field of view, Kalibr pinhole-equidistant intrinsics of the
  ZR300 class, images saved at 10 Hz.
- IMU noise: the BMI055 data-sheet densities (accelerometer 150 µg/√Hz = 1.47e-3 m/s²/√Hz,
  gyroscope 0.014 °/s/√Hz = 2.44e-4 rad/s/√Hz) and bias random walks 8e-5 m/s³/√Hz, 7e-7
  rad/s²/√Hz — the nominal figures behind the authors' ROVIOLI config `imu-realsense-zr300.yaml`
  (which inflates them ×5 for the estimator).
- T_C_I: IMU triad a few millimetres from the fisheye, axes nearly aligned.
- Wheels: base 0.50 m, radius 0.10 m, 4096 ticks per revolution (1024-line quadrature), 100 Hz.
"""

from __future__ import annotations

import numpy as np

from app.benchmarks.generate.odometry import WheelGeometry
from app.benchmarks.spec import CalibrationSpec, CameraSpec, ImuSpec, WheelSpec, matrix4
from app.scoring.geometry import R_C_CP, T_C_CP

G = 9.80665


def _rot_y(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def nominal_T_VC() -> np.ndarray:
    """(4, 4) camera pose in V: R_VC = R_y(3° down) · R_C_Cpᵀ, origin (0.26, 0.0, 0.72) m."""
    T = np.eye(4)
    T[:3, :3] = _rot_y(np.radians(3.0)) @ R_C_CP.T
    T[:3, 3] = [0.26, 0.0, 0.72]
    return T


def nominal_T_C_I() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rot_z(np.radians(0.4)) @ _rot_y(np.radians(-0.3))
    T[:3, 3] = [-0.0052, 0.0041, 0.0013]
    return T


WHEELS = WheelGeometry(wheel_base_m=0.50, wheel_radius_m=0.10, ticks_per_revolution=4096, rate_hz=100.0)


def nominal_calibration() -> CalibrationSpec:
    return CalibrationSpec(
        sensor="Intel RealSense ZR300 (simulated)",
        T_VC=matrix4(nominal_T_VC()),
        T_C_Cp=matrix4(T_C_CP),
        T_C_I=matrix4(nominal_T_C_I()),
        time_shift_cam_imu_s=0.0,
        camera=CameraSpec(
            intrinsics=(255.9, 256.1, 319.4, 239.8),
            distortion_coeffs=(0.00641, 0.01992, -0.01845, 0.00457),
            resolution=(640, 480),
            fov_deg=166.5,
            rate_hz=10.0,
        ),
        imu=ImuSpec(
            accelerometer_noise_density=150e-6 * G,
            accelerometer_random_walk=8.0e-5,
            gyroscope_noise_density=float(np.radians(0.014)),
            gyroscope_random_walk=7.0e-7,
        ),
        wheels=WheelSpec(
            wheel_base_m=WHEELS.wheel_base_m,
            wheel_radius_m=WHEELS.wheel_radius_m,
            ticks_per_revolution=WHEELS.ticks_per_revolution,
            rate_hz=WHEELS.rate_hz,
        ),
    )
