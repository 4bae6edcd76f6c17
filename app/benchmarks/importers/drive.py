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

import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from app.benchmarks.errors import ImportFailed
from app.benchmarks.folder import (
    GROUNDTRUTH_FILE,
    IMAGE_TIMESTAMPS_FILE,
    IMU_FILE,
    ODOMETRY_FILE,
    read_benchmark,
    session_dir,
)
from app.benchmarks.generate.presets import KNOWN_MAPPING
from app.benchmarks.importers.bags import TF_TOPIC, read_bag
from app.benchmarks.importers.calibration import calibration_from_files
from app.benchmarks.importers.poses import read_pose_file
from app.benchmarks.naming import STAMP_PATTERN, session_name
from app.benchmarks.spec import (
    BENCHMARK_FILE,
    CALIBRATION_FILE,
    DEFAULT_ALIGNMENT,
    DEFAULT_RANK_BY,
    BenchmarkSpec,
    LocationSpec,
    Role,
    SessionSpec,
    SourceSpec,
    Split,
    TrackKind,
    TrackSpec,
    dump_yaml_model,
)
from app.scoring.formats import format_timestamps, format_trajectory
from app.scoring.geometry import T_C_CP, se3_inverse
from app.scoring.trajectory import Trajectory
from app.scoring.types import FloatArray, IntArray

STAMP_RE = re.compile(STAMP_PATTERN)
LOCATION_TOKEN_RE = re.compile(r"(?:^|(?<=[_.\-]))([A-Za-z][A-Za-z0-9]*)[_\-]([BF]\d+)(?=$|[_.\-])")
LIDAR_RE = re.compile(r"T_Wl_C", re.IGNORECASE)
ENCODER_RE = re.compile(r"T_Cp0_C", re.IGNORECASE)
POSE_SUFFIXES = {".txt", ".csv"}
YAML_SUFFIXES = {".yaml", ".yml"}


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
