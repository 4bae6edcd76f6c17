"""`drivebench dataset import-drive RAW OUT`: real Segway DRIVE downloads → a benchmark folder.

Which file belongs to which session (files are searched recursively under RAW):
- the session's **start stamp** is the first `YYYY-MM-DD_hh-mm-ss` in the file name;
- its **location** is the first `<building>_<floor>` token — floor = `B` or `F` plus digits, between
  `_`/`-`/`.` or the ends (`B2_F1`, `B6_B1`, `joycity_F7`, `lvdi_B1`; `B2-F1` as the authors'
  folders spell it reads as `B2_F1`) — in the file name, else in the names of its folders below
  RAW (nearest first). `B2_lidar_2018-09-21_14-46-46__B2_F1_T_Wl_C.txt`
  and `B2_F1/lidar_2018-09-21_14-46-46_T_Wl_C.txt` both belong to `B2_F1/2018-09-21_14-46-46`.
- the **kind** comes from the name: `T_Wl_C` (any case) lidar reference `T_WL_C` (ground truth);
  `T_Cp0_C` encoder reference `T_Cp(t0)C`; `*.bag` the ROS1 bag; `*.yaml` / `*.yml` calibration.
  A calibration file without a stamp applies to every session of its location, or to all sessions
  when it names no location either; several calibration files of a session are merged (e.g. a
  Kalibr camchain and an IMU yaml).

Pose files: rows `time x y z qx qy qz qw`, separated by spaces or commas; `#` comments and one
header line are skipped. The authors' internal order `qw qx qy qz` is recognised too
(`detect_quaternion_order`: only the right reading makes the pseudo-camera's z axis point up).
The time unit is detected from the values (`detect_time_unit`): epoch
magnitudes (≥1e17 ns, ≥1e14 µs, ≥1e11 ms, ≥1e8 s), otherwise from the median step of a 10–40 Hz
stream. Times are converted to int64 ns exactly (decimal arithmetic, never through float).

Outputs per session (DESIGN §3.2): `groundtruth.txt` = the lidar reference as given;
`odometry.txt` = `T_C(t0)C = T_C_Cp · T_Cp(t0)C` from the encoder reference, or, without one, from
the bag's `/tf0` camera poses `T_EC` re-based on the first (`T_EC(t0)⁻¹ · T_EC`);
`image_timestamps.txt` = header stamps of `/cam0/image_raw` (else the encoder reference's, else the
lidar reference's times); `imu.txt` (when the bag has `/imu0`): `t wx wy wz ax ay az` (rad/s,
m/s², IMU frame); `calibration.yaml` from the calibration files — our own schema, or Kalibr's
`cam0` (`T_cam_imu`, intrinsics, distortion) and IMU noise keys, or a maplab sensor yaml's
`sigmas`; anything missing (DRIVE files do
not state T_VC or the wheel geometry) is filled with the nominal CAD values and reported as a warning.

Splits: a location with two or more lidar sessions gets a mapping session (`train`): the paper's
mapping session when present (B2_F1/2018-09-28_15-54-50, B6_B1/2018-08-02_18-42-03), else its
longest lidar session. Other lidar sessions are `test`; sessions without lidar are `train` without
ground truth. Edit `benchmark.yaml` to choose differently.
"""

from __future__ import annotations

import itertools
import re
import shutil
from collections.abc import Iterable
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import ValidationError

from app.benchmarks.errors import ImportFailed
from app.benchmarks.folder import (
    GROUNDTRUTH_FILE,
    IMAGE_TIMESTAMPS_FILE,
    IMU_FILE,
    ODOMETRY_FILE,
    read_benchmark,
    session_dir,
)
from app.benchmarks.generate.calibration import nominal_calibration
from app.benchmarks.generate.presets import KNOWN_MAPPING
from app.benchmarks.naming import STAMP_PATTERN, session_name
from app.benchmarks.spec import (
    BENCHMARK_FILE,
    CALIBRATION_FILE,
    DEFAULT_ALIGNMENT,
    DEFAULT_RANK_BY,
    BenchmarkSpec,
    CalibrationSpec,
    CameraSpec,
    ImuSpec,
    LocationSpec,
    Role,
    SessionSpec,
    SourceSpec,
    Split,
    TrackKind,
    TrackSpec,
    dump_yaml_model,
)
from app.scoring.errors import ScoringError
from app.scoring.formats import format_timestamps, format_trajectory, parse_trajectory
from app.scoring.geometry import T_C_CP, se3_inverse
from app.scoring.trajectory import Trajectory

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

STAMP_RE = re.compile(STAMP_PATTERN)
LOCATION_TOKEN_RE = re.compile(r"(?:^|(?<=[_.\-]))([A-Za-z][A-Za-z0-9]*)[_\-]([BF]\d+)(?=$|[_.\-])")
LIDAR_RE = re.compile(r"T_Wl_C", re.IGNORECASE)
ENCODER_RE = re.compile(r"T_Cp0_C", re.IGNORECASE)
POSE_SUFFIXES = {".txt", ".csv"}
YAML_SUFFIXES = {".yaml", ".yml"}

CAMERA_TOPIC = "/cam0/image_raw"
IMU_TOPIC = "/imu0"
TF_TOPIC = "/tf0"


@dataclass(frozen=True)
class ImportReport:
    root: Path
    sessions: int
    locations: int
    warnings: tuple[str, ...]


@dataclass
class _RawSession:
    location: str
    stamp: str
    lidar: list[Path] = field(default_factory=list)
    encoder: list[Path] = field(default_factory=list)
    bags: list[Path] = field(default_factory=list)
    calibration: list[Path] = field(default_factory=list)

    @property
    def name(self) -> str:
        return f"{self.location}/{self.stamp}"


# --------------------------------------------------------------------------------------------------
# Names


def location_of(path: Path, raw: Path) -> str | None:
    """The first `<building>_<floor>` token of the file name, else of its folders (nearest first)."""
    names = [path.name, *[p.name for p in path.relative_to(raw).parents if p.name]]
    for name in names:
        match = LOCATION_TOKEN_RE.search(name)
        if match:
            return f"{match.group(1)}_{match.group(2)}"
    return None


def stamp_of(name: str) -> str | None:
    match = STAMP_RE.search(name)
    return match.group(0) if match else None


# --------------------------------------------------------------------------------------------------
# Pose files

_UNITS_NS = {"s": 10**9, "ms": 10**6, "us": 10**3, "ns": 1}


def detect_time_unit(values: list[Decimal]) -> str:
    """'s', 'ms', 'us' or 'ns' from timestamps (epoch magnitude, else the step of a 10–40 Hz stream)."""
    first = abs(values[0])
    if first >= Decimal("1e17"):
        return "ns"
    if first >= Decimal("1e14"):
        return "us"
    if first >= Decimal("1e11"):
        return "ms"
    if first >= Decimal("1e8"):
        return "s"
    steps = sorted(b - a for a, b in itertools.pairwise(values) if b > a)
    if not steps:
        return "s"
    step = steps[len(steps) // 2]
    if step < 5:
        return "s"
    if step < 5000:
        return "ms"
    if step < 5_000_000:
        return "us"
    return "ns"


def detect_quaternion_order(path: Path, quats: list[list[str]]) -> str:
    """'xyzw' (TUM, as the DRIVE site documents) or 'wxyz' (the authors' internal format).

    The files hold camera poses in a gravity-aligned world (W_L, Cp(t0)) of a planar robot, so in
    the right reading the pseudo-camera's z axis, R_WC · R_C_Cp · e_z, points up; in the wrong one
    it does not. The reading with the larger median up-component wins if it is clearly up.
    """
    from app.scoring.geometry import R_C_CP, quat_to_matrix

    try:
        q = np.array(quats[:: max(len(quats) // 500, 1)], dtype=np.float64)
    except ValueError:
        raise ImportFailed(f"{path}: quaternion columns are not numbers") from None
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    usable = (norm[:, 0] > 0.0) & np.all(np.isfinite(q), axis=1)  # the scorer reports the others
    if not np.any(usable):
        raise ImportFailed(f"{path}: no usable quaternion")
    q = q[usable] / norm[usable]
    readings = {"xyzw": q, "wxyz": q[:, [1, 2, 3, 0]]}
    up = {k: float(np.median((quat_to_matrix(v) @ R_C_CP)[:, 2, 2])) for k, v in readings.items()}
    best = max(up, key=lambda k: up[k])
    if up[best] < np.cos(np.radians(30.0)):
        raise ImportFailed(
            f"{path}: cannot tell the quaternion order: in neither reading (qx qy qz qw or qw qx qy qz) "
            "does the pseudo-camera's z axis point up"
        )
    return best


def _is_number(token: str) -> bool:
    try:
        Decimal(token)
    except InvalidOperation:
        return False
    return True


def read_pose_file(path: Path) -> Trajectory:
    """Rows `time x y z qx qy qz qw` (space/comma separated) → Trajectory with exact ns times."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ImportFailed(f"{path}: cannot be read ({exc})") from None
    rows: list[tuple[int, list[str]]] = []
    for number, raw_line in enumerate(text.splitlines(), start=1):
        tokens = raw_line.split("#", 1)[0].replace(",", " ").split()
        if not tokens:
            continue
        if not rows and not _is_number(tokens[0]):
            continue  # a header line such as "time,x,y,z,qx,qy,qz,qw"
        if len(tokens) != 8:
            raise ImportFailed(
                f"{path}: line {number}: expected 8 columns 'time x y z qx qy qz qw', found {len(tokens)}"
            )
        rows.append((number, tokens))
    if len(rows) < 2:
        raise ImportFailed(f"{path}: fewer than 2 poses")
    try:
        times = [Decimal(tokens[0]) for _, tokens in rows]
    except InvalidOperation:
        bad = next(n for n, t in rows if not _is_number(t[0]))
        raise ImportFailed(f"{path}: line {bad}: time is not a number") from None
    unit = detect_time_unit(times)
    scale = _UNITS_NS[unit]
    order = detect_quaternion_order(path, [tokens[4:] for _, tokens in rows])
    lines = [""] * (rows[-1][0])
    for (number, tokens), t in zip(rows, times, strict=True):
        ns = t * scale
        if ns != ns.to_integral_value():
            ns = ns.quantize(Decimal(1))  # finer than 1 ns cannot be represented; round
        whole, frac = divmod(int(ns), 10**9)
        quat = tokens[4:] if order == "xyzw" else [*tokens[5:], tokens[4]]
        lines[number - 1] = f"{whole}.{frac:09d} " + " ".join(tokens[1:4] + quat)
    try:
        traj: Trajectory = parse_trajectory("\n".join(lines) + "\n", "tum", source=str(path))
    except ScoringError as exc:
        raise ImportFailed(str(exc).replace("seconds", f"{unit} (detected)", 1)) from None
    return traj


# --------------------------------------------------------------------------------------------------
# Bags


@dataclass(frozen=True, eq=False)
class BagContents:
    """What the importer uses of a session's ROS1 bag (times are header stamps, int64 ns)."""

    image_t_ns: IntArray
    imu_t_ns: IntArray
    imu: FloatArray  # (M, 6) wx wy wz ax ay az
    tf: Trajectory | None  # /tf0 camera poses T_EC


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def read_bag(path: Path) -> BagContents:
    """Read `/cam0/image_raw` stamps, `/imu0` and `/tf0` from a ROS1 bag with `rosbags`."""
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    typestore = get_typestore(Stores.ROS1_NOETIC)
    images: list[int] = []
    imu_t: list[int] = []
    imu: list[tuple[float, ...]] = []
    tf_t: list[int] = []
    tf_p: list[tuple[float, float, float]] = []
    tf_q: list[tuple[float, float, float, float]] = []
    try:
        with Reader(path) as reader:
            wanted = [c for c in reader.connections if c.topic in (CAMERA_TOPIC, IMU_TOPIC, TF_TOPIC)]
            for conn in wanted:
                if conn.msgtype not in typestore.types and conn.msgdef.data:
                    typestore.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
            for conn, _, raw in reader.messages(connections=wanted):
                if conn.topic == CAMERA_TOPIC:
                    # Every stamped message starts with std_msgs/Header: seq, sec, nsec (uint32 LE);
                    # reading it from the bytes avoids decoding each image.
                    sec = int.from_bytes(raw[4:8], "little")
                    nsec = int.from_bytes(raw[8:12], "little")
                    images.append(sec * 1_000_000_000 + nsec)
                    continue
                msg: Any = typestore.deserialize_ros1(raw, conn.msgtype)
                if conn.topic == IMU_TOPIC:
                    w, a = msg.angular_velocity, msg.linear_acceleration
                    imu_t.append(_stamp_ns(msg.header.stamp))
                    imu.append((w.x, w.y, w.z, a.x, a.y, a.z))
                    continue
                for stamp, p, q in _poses_of(msg, conn.msgtype, path):
                    tf_t.append(stamp)
                    tf_p.append(p)
                    tf_q.append(q)
    except ImportFailed:
        raise
    except Exception as exc:  # rosbags raises several unrelated types for damaged bags
        raise ImportFailed(f"{path}: not a readable ROS1 bag ({type(exc).__name__}: {exc})") from None
    tf = None
    if tf_t:
        order = np.argsort(np.asarray(tf_t, dtype=np.int64), kind="stable")
        t_ns = np.asarray(tf_t, dtype=np.int64)[order]
        keep = np.concatenate([[True], np.diff(t_ns) > 0])  # repeated stamps: first wins
        tf = Trajectory.create(
            t_ns[keep], np.asarray(tf_p)[order][keep], _unit(np.asarray(tf_q)[order][keep], path)
        )
    return BagContents(
        image_t_ns=np.unique(np.asarray(images, dtype=np.int64)),
        imu_t_ns=np.asarray(imu_t, dtype=np.int64),
        imu=np.asarray(imu, dtype=np.float64).reshape(-1, 6),
        tf=tf,
    )


def _unit(q: FloatArray, path: Path) -> FloatArray:
    norm = np.linalg.norm(q, axis=1)
    if np.any(np.abs(norm - 1.0) > 1e-3):
        raise ImportFailed(f"{path}: {TF_TOPIC} holds quaternions that are not unit length")
    out: FloatArray = q / norm[:, None]
    return out


def _poses_of(
    msg: Any, msgtype: str, path: Path
) -> Iterable[tuple[int, tuple[float, float, float], tuple[float, float, float, float]]]:
    if msgtype.endswith("TFMessage"):
        for item in msg.transforms:
            yield from _poses_of(item, "geometry_msgs/msg/TransformStamped", path)
    elif msgtype.endswith("TransformStamped"):
        t, r = msg.transform.translation, msg.transform.rotation
        yield _stamp_ns(msg.header.stamp), (t.x, t.y, t.z), (r.x, r.y, r.z, r.w)
    elif msgtype.endswith("PoseStamped"):
        p, q = msg.pose.position, msg.pose.orientation
        yield _stamp_ns(msg.header.stamp), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)
    elif msgtype.endswith("Odometry"):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yield _stamp_ns(msg.header.stamp), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)
    else:
        raise ImportFailed(f"{path}: {TF_TOPIC} has message type {msgtype}, expected tf or pose messages")


# --------------------------------------------------------------------------------------------------
# Calibration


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


# --------------------------------------------------------------------------------------------------
# Import


def _collect(raw: Path) -> tuple[dict[str, _RawSession], list[tuple[Path, str | None]]]:
    sessions: dict[str, _RawSession] = {}
    shared_calibration: list[tuple[Path, str | None]] = []
    for path in sorted(p for p in raw.rglob("*") if p.is_file()):
        suffix = path.suffix.lower()
        stamp = stamp_of(path.name)
        is_pose = suffix in POSE_SUFFIXES and (LIDAR_RE.search(path.name) or ENCODER_RE.search(path.name))
        is_bag = suffix == ".bag"
        is_yaml = suffix in YAML_SUFFIXES
        if not (is_pose or is_bag or is_yaml):
            continue
        location = location_of(path, raw)
        if is_yaml and stamp is None:
            shared_calibration.append((path, location))
            continue
        if stamp is None:
            raise ImportFailed(f"{path}: no session start stamp (YYYY-MM-DD_hh-mm-ss) in the file name")
        if location is None:
            raise ImportFailed(
                f"{path}: cannot tell the location: expected a '<building>_<floor>' token such as B2_F1 "
                "in the file name or a folder name"
            )
        key = f"{location}/{stamp}"
        session = sessions.setdefault(key, _RawSession(location, stamp))
        if is_bag:
            session.bags.append(path)
        elif is_yaml:
            session.calibration.append(path)
        elif LIDAR_RE.search(path.name):
            session.lidar.append(path)
        else:
            session.encoder.append(path)
    return sessions, shared_calibration


def _single(paths: list[Path], what: str, session: str) -> Path | None:
    if len(paths) > 1:
        listed = ", ".join(str(p) for p in paths)
        raise ImportFailed(f"session {session}: more than one {what}: {listed}")
    return paths[0] if paths else None


def import_drive(raw: Path | str, out: Path | str) -> ImportReport:
    """Import the DRIVE downloads under `raw` into the new benchmark folder `out`."""
    raw_dir, root = Path(raw), Path(out)
    if not raw_dir.is_dir():
        raise ImportFailed(f"{raw_dir}: no such folder")
    if root.exists() and any(root.iterdir()):
        raise ImportFailed(f"{root}: output folder is not empty (choose a new folder)")
    sessions, shared = _collect(raw_dir)
    if not sessions:
        raise ImportFailed(f"{raw_dir}: no DRIVE session files (*_T_Wl_C.txt, *_T_Cp0_C.txt, *.bag) found")
    warnings: list[str] = []
    root.mkdir(parents=True, exist_ok=True)
    facts: dict[str, tuple[bool, float, float]] = {}
    try:
        for key in sorted(sessions):
            facts[key] = _import_session(sessions[key], shared, root, warnings)
        spec = _spec(raw_dir, sessions, facts)
        (root / BENCHMARK_FILE).write_text(dump_yaml_model(spec), encoding="utf-8")
        read_benchmark(root).validate()
    except BaseException:
        shutil.rmtree(root, ignore_errors=True)
        raise
    return ImportReport(
        root=root, sessions=len(sessions), locations=len(spec.locations), warnings=tuple(warnings)
    )


def _import_session(
    s: _RawSession, shared: list[tuple[Path, str | None]], root: Path, warnings: list[str]
) -> tuple[bool, float, float]:
    """Write one session's files; (has ground truth, length m, duration s)."""
    name = s.name
    lidar_path = _single(s.lidar, "lidar reference (*_T_Wl_C)", name)
    encoder_path = _single(s.encoder, "encoder reference (*_T_Cp0_C)", name)
    bag_path = _single(s.bags, "bag", name)
    groundtruth = read_pose_file(lidar_path) if lidar_path else None
    bag = read_bag(bag_path) if bag_path else None
    if encoder_path is not None:
        enc = read_pose_file(encoder_path)
        odometry = Trajectory.from_poses(enc.t_ns, T_C_CP[None] @ enc.poses())
    elif bag is not None and bag.tf is not None:
        T_EC = bag.tf.poses()
        odometry = Trajectory.from_poses(bag.tf.t_ns, se3_inverse(T_EC[:1]) @ T_EC)
    else:
        raise ImportFailed(
            f"session {name}: no wheel odometry (neither a *_T_Cp0_C file nor a bag with {TF_TOPIC})"
        )
    images = bag.image_t_ns if bag is not None and len(bag.image_t_ns) >= 2 else odometry.t_ns
    local = [p for p, loc in shared if loc in (None, s.location)]
    calibration, notes = calibration_from_files(sorted(local) + sorted(s.calibration))
    warnings.extend(f"session {name}: {note}" for note in notes)
    directory = session_dir(root, name)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / CALIBRATION_FILE).write_text(dump_yaml_model(calibration), encoding="utf-8")
    (directory / IMAGE_TIMESTAMPS_FILE).write_text(format_timestamps(images, "s"), encoding="utf-8")
    (directory / ODOMETRY_FILE).write_text(format_trajectory(odometry, "tum"), encoding="utf-8")
    if groundtruth is not None:
        (directory / GROUNDTRUTH_FILE).write_text(format_trajectory(groundtruth, "tum"), encoding="utf-8")
    if bag is not None and len(bag.imu_t_ns):
        (directory / IMU_FILE).write_text(_format_imu(bag.imu_t_ns, bag.imu), encoding="utf-8")
    reference = groundtruth if groundtruth is not None else odometry
    duration = (int(images[-1]) - int(images[0])) / 1e9
    return groundtruth is not None, round(reference.path_length_m(), 2), round(duration, 3)


def _format_imu(t_ns: IntArray, values: FloatArray) -> str:
    stamps = format_timestamps(t_ns, "s").splitlines()
    rows = [f"{t} " + " ".join(repr(v) for v in row) for t, row in zip(stamps, values.tolist(), strict=True)]
    return "# t[s] wx wy wz [rad/s] ax ay az [m/s^2], IMU frame\n" + "\n".join(rows) + "\n"


def _spec(
    raw: Path, sessions: dict[str, _RawSession], facts: dict[str, tuple[bool, float, float]]
) -> BenchmarkSpec:
    from datetime import datetime

    from app.benchmarks.naming import STAMP_FORMAT

    locations = sorted({s.location for s in sessions.values()})
    mapping: dict[str, str] = {}
    for location in locations:
        lidar = [k for k, s in sessions.items() if s.location == location and facts[k][0]]
        if len(lidar) < 2:
            continue
        known = KNOWN_MAPPING.get(location)
        chosen = f"{location}/{known}" if known and f"{location}/{known}" in lidar else None
        mapping[location] = chosen or max(sorted(lidar), key=lambda k: facts[k][1])
    specs = []
    for key in sorted(sessions):
        s = sessions[key]
        has_gt, length, duration = facts[key]
        is_mapping = mapping.get(s.location) == key
        specs.append(
            SessionSpec(
                name=session_name(s.location, datetime.strptime(s.stamp, STAMP_FORMAT)),
                location=s.location,
                split=Split.TEST if has_gt and not is_mapping else Split.TRAIN,
                role=Role.MAPPING if is_mapping else Role.TEST,
                start_time=datetime.strptime(s.stamp, STAMP_FORMAT),
                groundtruth=has_gt,
                length_m=length,
                duration_s=duration,
            )
        )
    draft = BenchmarkSpec(
        name="segway-drive",
        version="1",
        description=f"Segway DRIVE sessions imported from {raw.name}",
        source=SourceSpec(kind="drive-import", raw=raw.name),
        locations=tuple(LocationSpec(name=loc) for loc in locations),
        sessions=tuple(specs),
    )
    tracks = []
    for kind, track_name in (
        (TrackKind.ODOMETRY, "odometry"),
        (TrackKind.MAPPING, "mapping"),
        (TrackKind.PLACE_RECOGNITION, "place-recognition"),
    ):
        track = TrackSpec(
            name=track_name, kind=kind, alignment=DEFAULT_ALIGNMENT[kind], rank_by=DEFAULT_RANK_BY[kind]
        )
        if draft.track_sessions(track):
            tracks.append(track)
    return BenchmarkSpec.model_validate({**draft.model_dump(), "tracks": [t.model_dump() for t in tracks]})
