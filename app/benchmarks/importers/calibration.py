"""A session's calibration files (our own schema, Kalibr's camchain and IMU keys, or a maplab sensor
yaml's `sigmas`) → CalibrationSpec, the missing parts filled with the nominal values.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from app.benchmarks.errors import ImportFailed
from app.benchmarks.generate.calibration import nominal_calibration
from app.benchmarks.importers.bags import CAMERA_TOPIC
from app.benchmarks.spec import (
    CalibrationSpec,
    CameraSpec,
    ImuSpec,
)


def _load_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise ImportFailed(f"{path}: {where}not valid YAML") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ImportFailed(f"{path}: cannot be read ({exc})") from None
    if not isinstance(data, dict):
        raise ImportFailed(f"{path}: expected a mapping at the top level")
    return data


def calibration_from_files(paths: list[Path]) -> tuple[CalibrationSpec, list[str]]:
    """Our schema, or Kalibr camchain/IMU keys; missing parts from the nominal calibration."""
    where = ", ".join(str(p) for p in paths) or "no calibration file"
    data: dict[str, Any] = {}
    for path in paths:
        data.update(_load_yaml(path))
    nominal = nominal_calibration()
    if "T_VC" in data and "camera" in data:
        try:
            return CalibrationSpec.model_validate(data), []
        except ValidationError as exc:
            first = exc.errors(include_url=False)[0]
            field_path = ".".join(str(k) for k in first["loc"])
            raise ImportFailed(f"{where}: {field_path}: {first['msg']}") from None
    warnings: list[str] = []
    update: dict[str, Any] = {}
    try:
        cam = data.get("cam0")
        if isinstance(cam, dict):
            camera = {
                "intrinsics": tuple(cam["intrinsics"]),
                "distortion_coeffs": tuple(cam["distortion_coeffs"]),
                "resolution": tuple(cam["resolution"]),
                "distortion_model": cam.get("distortion_model", "equidistant"),
                "camera_model": cam.get("camera_model", "pinhole"),
                "topic": cam.get("rostopic", CAMERA_TOPIC),
            }
            update["camera"] = CameraSpec.model_validate({**nominal.camera.model_dump(), **camera})
            if "T_cam_imu" in cam:
                update["T_C_I"] = tuple(tuple(float(v) for v in row) for row in cam["T_cam_imu"])
            if "timeshift_cam_imu" in cam:
                update["time_shift_cam_imu_s"] = float(cam["timeshift_cam_imu"])
        else:
            warnings.append(f"{where}: no camera intrinsics (cam0); using the nominal ZR300 fisheye values")
        imu_keys: tuple[str, ...] = ("accelerometer_noise_density", "accelerometer_random_walk")
        imu_keys += ("gyroscope_noise_density", "gyroscope_random_walk")
        imu0 = data.get("imu0")
        imu_src: dict[str, Any] = imu0 if isinstance(imu0, dict) else data
        sigmas = data.get("sigmas")
        if isinstance(sigmas, dict):  # maplab / ROVIOLI sensor yaml (the authors' configs)
            imu_src = {
                "accelerometer_noise_density": sigmas.get("acc_noise_density"),
                "accelerometer_random_walk": sigmas.get("acc_bias_random_walk_noise_density"),
                "gyroscope_noise_density": sigmas.get("gyro_noise_density"),
                "gyroscope_random_walk": sigmas.get("gyro_bias_random_walk_noise_density"),
            }
            imu_src = {k: v for k, v in imu_src.items() if v is not None}
        if all(k in imu_src for k in imu_keys):
            imu = {k: float(imu_src[k]) for k in imu_keys}
            if "update_rate" in imu_src:
                imu["rate_hz"] = float(imu_src["update_rate"])
            update["imu"] = ImuSpec.model_validate({**nominal.imu.model_dump(), **imu})
        else:
            warnings.append(f"{where}: no IMU noise figures; using the nominal BMI055 values")
        for key in ("T_VC", "T_V_C", "T_vehicle_cam"):
            if key in data:
                update["T_VC"] = tuple(tuple(float(v) for v in row) for row in data[key])
                break
        else:
            warnings.append(f"{where}: no T_VC; using the nominal CAD extrinsics")
        warnings.append(f"{where}: no wheel geometry; using the nominal wheel base and encoder resolution")
        merged = nominal.model_dump()
        for key, value in update.items():
            merged[key] = value.model_dump() if isinstance(value, CameraSpec | ImuSpec) else value
        return CalibrationSpec.model_validate(merged), warnings
    except (KeyError, TypeError, ValueError) as exc:
        raise ImportFailed(f"{where}: calibration not understood ({type(exc).__name__}: {exc})") from None
