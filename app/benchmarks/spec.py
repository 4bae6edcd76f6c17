"""Typed definition of a benchmark: `benchmark.yaml` and each session's `calibration.yaml`.

DESIGN §3.2 (layout), §5 (tracks and their protocols), §6 (rules). Every model forbids unknown
keys, so a typo in a YAML file is an error naming the field instead of a silently ignored setting.
Loading a file through `load_benchmark_spec` / `load_calibration` turns every problem into one
`InvalidBenchmarkFile` whose message names the file and the field path (e.g.
`benchmark.yaml: sessions[3] (B2_F1/2018-09-21_14-46-46).split: Input should be 'train' or 'test'`).

Frames (paper §III-B, DESIGN §3.1): `C` camera (x right, y down, z forward), `Cp` pseudo-camera
(origin at C, x forward, y left, z up), `V` vehicle (x forward, y left, z up, origin on the ground
under the axle centre), `I` IMU (accelerometer triad). `T_YX` maps X coordinates into Y.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from datetime import datetime
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeVar

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from app.benchmarks.errors import InvalidBenchmarkFile
from app.benchmarks.kinds import TrackKind
from app.benchmarks.metrics import DEFAULT_RANK_BY, RANK_METRICS, RANK_METRICS_BY_KIND
from app.benchmarks.naming import LOCATION_RE, STAMP_FORMAT, split_session_name
from app.scoring.geometry import T_C_CP
from app.scoring.types import FloatArray

if TYPE_CHECKING:  # the scorer's option types are built lazily (see TrackSpec)
    from app.scoring.options import EvaluationOptions, PlaceRecOptions


BENCHMARK_FILE = "benchmark.yaml"
CALIBRATION_FILE = "calibration.yaml"


class Split(StrEnum):
    TRAIN = "train"  # ground truth public (participants evaluate locally)
    TEST = "test"  # ground truth hidden, scored by the service


class Role(StrEnum):
    MAPPING = "mapping"  # the location's map session of the place-recognition track
    TEST = "test"


AlignmentName = Literal["none", "se3", "sim3", "posyaw", "origin"]
AssociationName = Literal["one-to-one", "nearest"]

DEFAULT_ALIGNMENT: dict[TrackKind, AlignmentName] = {
    TrackKind.ODOMETRY: "posyaw",
    TrackKind.MAPPING: "se3",
    TrackKind.PLACE_RECOGNITION: "none",
}


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


# --------------------------------------------------------------------------------------------------
# benchmark.yaml


class LocationSpec(_Model):
    """A place where sessions were recorded (a building floor), e.g. `B2_F1`."""

    name: str
    description: str = ""

    @field_validator("name")
    @classmethod
    def _name_form(cls, value: str) -> str:
        if not LOCATION_RE.match(value):
            raise ValueError("location names use letters, digits and single underscores (e.g. 'B2_F1')")
        return value


class SessionSpec(_Model):
    """One recording session (sequence): `<location>/<YYYY-MM-DD_hh-mm-ss>`, local start time."""

    name: str
    location: str
    split: Split
    role: Role = Role.TEST
    start_time: datetime = Field(description="local time at the start of the recording (naive)")
    groundtruth: bool = Field(True, description="a lidar reference T_WL_C exists for this session")
    groundtruth_in_plots: bool = Field(
        False, description="public pages may draw this session's ground truth (always true for train)"
    )
    duration_s: float | None = Field(None, ge=0.0, description="time span of the image stream")
    length_m: float | None = Field(None, ge=0.0, description="travelled distance (reference path)")
    description: str = ""

    @model_validator(mode="after")
    def _consistent(self) -> SessionSpec:
        try:
            location, stamp = split_session_name(self.name)
        except ValueError as exc:
            raise ValueError(str(exc)) from None
        if location != self.location:
            raise ValueError(f"name {self.name!r} does not start with its location {self.location!r}")
        if self.start_time.tzinfo is not None:
            raise ValueError("start_time is the local wall-clock time: give it without a time zone")
        if stamp != self.start_time.replace(microsecond=0):
            raise ValueError(
                f"start_time {self.start_time.isoformat()} does not match the name's "
                f"{stamp.strftime(STAMP_FORMAT)}"
            )
        if self.groundtruth_in_plots and not self.groundtruth:
            raise ValueError("groundtruth_in_plots is set but the session has no ground truth")
        return self

    @property
    def shows_groundtruth(self) -> bool:
        """Whether plots may draw this session's ground truth (train ground truth is public anyway)."""
        return self.groundtruth and (self.split is Split.TRAIN or self.groundtruth_in_plots)


class RulesSpec(_Model):
    """Anti-overfitting and upload rules (DESIGN §6), per benchmark with optional per-track override."""

    max_per_day: int = Field(3, ge=1, description="scored submissions per user and track, rolling 24 h")
    max_per_month: int = Field(20, ge=1, description="per user and track, rolling 30 days")
    min_gap_s: float = Field(600.0, ge=0.0, description="minimum time between two submissions")
    max_rejected_per_day: int = Field(10, ge=0, description="separate small quota for rejected uploads")
    anonymous_expiry_days: int = Field(30, ge=1, description="anonymous entries disappear after this")
    max_upload_bytes: int = Field(50 * 1024**2, ge=1)
    max_files: int = Field(500, ge=1)
    max_uncompressed_bytes: int = Field(512 * 1024**2, ge=1)
    max_compression_ratio: float = Field(200.0, gt=1.0)

    @model_validator(mode="after")
    def _ordered(self) -> RulesSpec:
        if self.max_per_month < self.max_per_day:
            raise ValueError("max_per_month must be at least max_per_day")
        if self.max_uncompressed_bytes < self.max_upload_bytes:
            raise ValueError("max_uncompressed_bytes must be at least max_upload_bytes")
        return self


class PlaceRecParams(_Model):
    """Protocol of a place-recognition track (DESIGN §4.8)."""

    mode: Literal["paper", "strict"] = "paper"
    interval_m: float = Field(5.0, gt=0.0, description="s_PRF bin length Δ")
    gravity_deg: float = Field(15.0, gt=0.0, lt=180.0, description="gravity-check threshold")
    reference: Literal["groundtruth", "odometry"] = Field(
        "groundtruth", description="reference trajectory of the chain test"
    )
    query_rate_hz: float = Field(1.0, gt=0.0, description="rate of the query frames (absolute recall)")


class TrackSpec(_Model):
    """A leaderboard with a fixed protocol (DESIGN §5).

    `sessions` lists the scored sessions explicitly; left out, it is every test-split session with
    ground truth (for place recognition: those of role `test`, paired with their location's mapping
    session), optionally restricted to `locations`. Defaults by kind: odometry → `posyaw`, ranked by
    pooled drift t_err; mapping → `se3` (`sim3` for methods that declare themselves monocular),
    ranked by mean ATE RMSE; place recognition → ranked by pooled N_tp / L.
    """

    name: str = Field(pattern=r"^[a-z0-9][a-z0-9-]*$")
    kind: TrackKind
    title: str = ""
    description: str = ""
    sessions: tuple[str, ...] | None = None
    locations: tuple[str, ...] | None = None
    alignment: AlignmentName
    monocular_alignment: AlignmentName = "sim3"
    association: AssociationName = "one-to-one"
    max_diff_s: float = Field(0.02, gt=0.0)
    offset_s: float = 0.0
    rpe_delta: float = Field(2.0, gt=0.0)
    rpe_unit: Literal["s", "m", "f"] = "s"
    rpe_pairs: Literal["all", "consecutive"] = "all"
    rpe_pairs_from: Literal["ref", "est"] = "ref"
    drift_lengths_m: tuple[float, ...] = (10.0, 20.0, 50.0, 100.0, 200.0)
    ate_thresholds_m: tuple[float, ...] = Field(
        (0.1, 0.2, 0.5, 1.0, 2.0, 5.0), description="robustness view: fraction of sessions under each"
    )
    place_recognition: PlaceRecParams = PlaceRecParams()
    rank_by: str
    rules: RulesSpec | None = None

    @model_validator(mode="before")
    @classmethod
    def _kind_defaults(cls, data: Any) -> Any:
        if isinstance(data, Mapping):
            try:
                kind = TrackKind(str(data.get("kind")))
            except ValueError:
                return data  # the field validator reports the bad kind
            filled = dict(data)
            filled.setdefault("alignment", DEFAULT_ALIGNMENT[kind])
            filled.setdefault("rank_by", DEFAULT_RANK_BY[kind])
            return filled
        return data

    @field_validator("drift_lengths_m", "ate_thresholds_m")
    @classmethod
    def _positive_ascending(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        if not value:
            raise ValueError("give at least one value")
        if any(not math.isfinite(v) or v <= 0.0 for v in value):
            raise ValueError("values must be finite and positive")
        if any(b <= a for a, b in itertools.pairwise(value)):
            raise ValueError("values must be strictly increasing")
        return value

    @model_validator(mode="after")
    def _rank_metric(self) -> TrackSpec:
        allowed = RANK_METRICS_BY_KIND[self.kind]
        if self.rank_by not in allowed:
            raise ValueError(
                f"rank_by {self.rank_by!r} is not one of {sorted(allowed)} for a {self.kind} track"
            )
        if self.kind is TrackKind.PLACE_RECOGNITION and self.alignment != "none":
            raise ValueError("a place-recognition track has no trajectory alignment: leave alignment out")
        return self

    @property
    def higher_is_better(self) -> bool:
        return RANK_METRICS[self.rank_by]

    def evaluation_options(self, *, monocular: bool = False) -> EvaluationOptions:
        """The scorer options of this track's protocol; `monocular` selects `monocular_alignment`."""
        from app.scoring.options import (
            Alignment,
            AssociationMethod,
            EvaluationOptions,
            PairsFrom,
            RpePairs,
            RpeUnit,
        )

        return EvaluationOptions(
            align=Alignment(self.monocular_alignment if monocular else self.alignment),
            association=AssociationMethod(self.association),
            max_diff_s=self.max_diff_s,
            offset_s=self.offset_s,
            rpe_delta=self.rpe_delta,
            rpe_unit=RpeUnit(self.rpe_unit),
            rpe_pairs=RpePairs(self.rpe_pairs),
            rpe_pairs_from=PairsFrom(self.rpe_pairs_from),
            drift_lengths_m=tuple(self.drift_lengths_m),
        )

    def placerec_options(self) -> PlaceRecOptions:
        """The place-recognition options of this track (paper defaults for the model constants)."""
        from app.scoring.options import PlaceRecMode, PlaceRecOptions

        params = self.place_recognition
        return PlaceRecOptions(
            mode=PlaceRecMode(params.mode), interval_m=params.interval_m, gravity_deg=params.gravity_deg
        )


class SourceSpec(_Model):
    """Where the benchmark's data came from (provenance shown on the home page)."""

    kind: Literal["generated", "drive-import", "manual"]
    preset: str | None = None
    seed: int | None = None
    generator_version: str | None = None
    raw: str | None = Field(None, description="importer: the raw folder's name")


class BenchmarkSpec(_Model):
    """`benchmark.yaml`: locations, sessions, tracks and rules of one benchmark."""

    name: str = Field(min_length=1)
    version: str = Field(min_length=1)
    description: str = ""
    public_copy: bool = Field(
        False, description="a participant's copy (export-public): test ground truth is absent by design"
    )
    source: SourceSpec | None = None
    locations: tuple[LocationSpec, ...] = Field(min_length=1)
    sessions: tuple[SessionSpec, ...] = Field(min_length=1)
    tracks: tuple[TrackSpec, ...] = ()
    rules: RulesSpec = RulesSpec()

    @model_validator(mode="after")
    def _references(self) -> BenchmarkSpec:
        _unique("locations", [loc.name for loc in self.locations])
        _unique("sessions", [s.name for s in self.sessions])
        _unique("tracks", [t.name for t in self.tracks])
        locations = {loc.name for loc in self.locations}
        by_name = {s.name: s for s in self.sessions}
        mapping_of: dict[str, str] = {}
        for i, session in enumerate(self.sessions):
            if session.location not in locations:
                raise ValueError(
                    f"sessions[{i}] ({session.name}): location {session.location!r} is not listed"
                )
            if session.role is Role.MAPPING:
                if session.location in mapping_of:
                    raise ValueError(
                        f"sessions[{i}] ({session.name}): location {session.location!r} already has the "
                        f"mapping session {mapping_of[session.location]}"
                    )
                mapping_of[session.location] = session.name
        for i, track in enumerate(self.tracks):
            where = f"tracks[{i}] ({track.name})"
            for loc in track.locations or ():
                if loc not in locations:
                    raise ValueError(f"{where}.locations: {loc!r} is not a listed location")
            for name in track.sessions or ():
                listed = by_name.get(name)
                if listed is None:
                    raise ValueError(f"{where}.sessions: {name!r} is not a listed session")
                if not listed.groundtruth:
                    raise ValueError(f"{where}.sessions: {name!r} has no ground truth to score against")
                if track.locations is not None and listed.location not in track.locations:
                    raise ValueError(f"{where}.sessions: {name!r} is outside the track's locations")
            if track.kind is TrackKind.PLACE_RECOGNITION:
                for mapping, test in self.placerec_pairs(track):
                    if mapping == test:
                        raise ValueError(f"{where}.sessions: {test!r} is its location's mapping session")
                    if not by_name[mapping].groundtruth:
                        raise ValueError(f"{where}: mapping session {mapping!r} has no ground truth")
                for name in track.sessions or ():
                    if by_name[name].location not in mapping_of:
                        raise ValueError(
                            f"{where}.sessions: {name!r}: location {by_name[name].location!r} has no "
                            "mapping session"
                        )
            if not self.track_sessions(track):
                raise ValueError(f"{where}: the track has no session to score")
        return self

    # ---- look-ups --------------------------------------------------------------------------------

    def session(self, name: str) -> SessionSpec:
        for session in self.sessions:
            if session.name == name:
                return session
        from app.benchmarks.errors import UnknownSession

        raise UnknownSession(f"benchmark {self.name!r} has no session {name!r}")

    def track(self, name: str) -> TrackSpec:
        for track in self.tracks:
            if track.name == name:
                return track
        from app.benchmarks.errors import UnknownTrack

        known = ", ".join(t.name for t in self.tracks) or "none"
        raise UnknownTrack(f"benchmark {self.name!r} has no track {name!r} (tracks: {known})")

    def mapping_session(self, location: str) -> SessionSpec | None:
        for session in self.sessions:
            if session.location == location and session.role is Role.MAPPING:
                return session
        return None

    def sessions_of(self, location: str) -> tuple[SessionSpec, ...]:
        return tuple(s for s in self.sessions if s.location == location)

    def track_sessions(self, track: TrackSpec) -> tuple[str, ...]:
        """Names of the sessions a submission to `track` must hold a file for, in benchmark order."""
        if track.sessions is not None:
            return tuple(track.sessions)
        chosen = []
        for session in self.sessions:
            if session.split is not Split.TEST or not session.groundtruth:
                continue
            if track.locations is not None and session.location not in track.locations:
                continue
            if track.kind is TrackKind.PLACE_RECOGNITION:
                mapping = self.mapping_session(session.location)
                if session.role is Role.MAPPING or mapping is None or not mapping.groundtruth:
                    continue
            chosen.append(session.name)
        return tuple(chosen)

    def placerec_pairs(self, track: TrackSpec) -> tuple[tuple[str, str], ...]:
        """(mapping session, test session) pairs of a place-recognition track, in benchmark order."""
        pairs = []
        for name in self.track_sessions(track):
            mapping = self.mapping_session(self.session(name).location)
            if mapping is not None:
                pairs.append((mapping.name, name))
        return tuple(pairs)

    def rules_for(self, track: TrackSpec) -> RulesSpec:
        return track.rules if track.rules is not None else self.rules


def _unique(what: str, names: Sequence[str]) -> None:
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise ValueError(f"{what}: {name!r} is listed twice")
        seen.add(name)


# --------------------------------------------------------------------------------------------------
# calibration.yaml

Matrix4 = tuple[
    tuple[float, float, float, float],
    tuple[float, float, float, float],
    tuple[float, float, float, float],
    tuple[float, float, float, float],
]


def _check_rigid(value: Matrix4) -> Matrix4:
    m = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(m)):
        raise ValueError("matrix has non-finite entries")
    if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError("last row of a rigid transform must be [0, 0, 0, 1]")
    R = m[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) <= 0.0:
        raise ValueError("rotation block is not a proper rotation (orthonormal, det +1) to 1e-6")
    return value


class CameraSpec(_Model):
    """Fisheye camera intrinsics in Kalibr's terms (pinhole projection, equidistant distortion)."""

    model: str = "Intel RealSense ZR300 fisheye"
    camera_model: Literal["pinhole", "omni"] = "pinhole"
    distortion_model: Literal["equidistant", "radtan", "fov"] = "equidistant"
    intrinsics: tuple[float, float, float, float] = Field(description="fu, fv, cu, cv in pixels")
    distortion_coeffs: tuple[float, ...] = Field(description="k1..k4 (equidistant)")
    resolution: tuple[int, int] = Field(description="width, height in pixels")
    fov_deg: float = Field(166.5, gt=0.0, le=360.0)
    rate_hz: float = Field(10.0, gt=0.0, description="rate at which images are saved")
    topic: str = "/cam0/image_raw"

    @model_validator(mode="after")
    def _distortion_count(self) -> CameraSpec:
        need = {"equidistant": 4, "radtan": 4, "fov": 1}[self.distortion_model]
        if len(self.distortion_coeffs) != need:
            raise ValueError(f"{self.distortion_model} distortion needs {need} coefficients")
        if min(self.intrinsics) <= 0.0 or min(self.resolution) <= 0:
            raise ValueError("focal lengths, principal point and resolution must be positive")
        return self


class ImuSpec(_Model):
    """IMU noise figures (continuous-time densities, Kalibr/VINS convention; BMI055 class)."""

    model: str = "Bosch BMI055"
    accelerometer_noise_density: float = Field(gt=0.0, description="m/s^2/sqrt(Hz)")
    accelerometer_random_walk: float = Field(gt=0.0, description="m/s^3/sqrt(Hz)")
    gyroscope_noise_density: float = Field(gt=0.0, description="rad/s/sqrt(Hz)")
    gyroscope_random_walk: float = Field(gt=0.0, description="rad/s^2/sqrt(Hz)")
    accelerometer_rate_hz: float = Field(250.0, gt=0.0)
    gyroscope_rate_hz: float = Field(200.0, gt=0.0)
    rate_hz: float = Field(200.0, gt=0.0, description="rate of /imu0 (accelerometer resampled to gyro)")
    topic: str = "/imu0"


class WheelSpec(_Model):
    """Wheel encoders of the differential drive (paper §III-C)."""

    wheel_base_m: float = Field(gt=0.0, description="distance between the wheel contact points")
    wheel_radius_m: float = Field(gt=0.0)
    ticks_per_revolution: int = Field(gt=0)
    rate_hz: float = Field(gt=0.0, description="encoder sampling rate")


class CalibrationSpec(_Model):
    """`calibration.yaml` of one session: extrinsics, intrinsics, IMU noise, wheel geometry."""

    sensor: str = "Intel RealSense ZR300"
    T_VC: Matrix4 = Field(description="camera pose in the vehicle frame (CAD drawing)")
    T_C_Cp: Matrix4 = Field(description="pseudo-camera in the camera frame (fixed by convention)")
    T_C_I: Matrix4 = Field(description="IMU (accelerometer triad) in the camera frame (Kalibr)")
    time_shift_cam_imu_s: float = Field(0.0, description="t_imu = t_cam + shift (Kalibr's timeshift)")
    camera: CameraSpec
    imu: ImuSpec
    wheels: WheelSpec

    @field_validator("T_VC", "T_C_Cp", "T_C_I")
    @classmethod
    def _rigid(cls, value: Matrix4) -> Matrix4:
        return _check_rigid(value)

    @field_validator("T_C_Cp")
    @classmethod
    def _pseudo_camera_convention(cls, value: Matrix4) -> Matrix4:
        if np.abs(np.asarray(value) - T_C_CP).max() > 1e-9:
            raise ValueError(
                "T_C_Cp must be the paper's convention: rotation rows (0,-1,0), (0,0,-1), (1,0,0)"
            )
        return value

    def matrix(self, name: Literal["T_VC", "T_C_Cp", "T_C_I"]) -> FloatArray:
        """A transform as a (4, 4) float64 array."""
        return np.array(getattr(self, name), dtype=np.float64)


def matrix4(m: FloatArray) -> Matrix4:
    """A (4, 4) array as the nested tuple the schema stores (exact float values)."""
    rows = [tuple(float(v) for v in row) for row in np.asarray(m, dtype=np.float64)]
    return (rows[0], rows[1], rows[2], rows[3])  # type: ignore[return-value]


# --------------------------------------------------------------------------------------------------
# YAML boundary

ModelT = TypeVar("ModelT", bound=BaseModel)


def _format_loc(data: Any, loc: tuple[int | str, ...]) -> str:
    """`sessions[3] (B2_F1/...).split` from a pydantic error location, naming list items by name."""
    parts: list[str] = []
    node = data
    for key in loc:
        if isinstance(key, int):
            label = f"[{key}]"
            child = node[key] if isinstance(node, list) and 0 <= key < len(node) else None
            if isinstance(child, Mapping) and isinstance(child.get("name"), str):
                label += f" ({child['name']})"
            parts.append(label)
            node = child
        else:
            parts.append(("." if parts else "") + str(key))
            node = node.get(key) if isinstance(node, Mapping) else None
    return "".join(parts) or "(top level)"


def parse_yaml_model(text: str, model: type[ModelT], *, source: str) -> ModelT:
    """Parse YAML text into `model`; every problem is an `InvalidBenchmarkFile` naming source and field."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise InvalidBenchmarkFile(source, f"{where}not valid YAML ({problem})") from None
    if not isinstance(data, Mapping):
        raise InvalidBenchmarkFile(source, "expected a mapping of fields at the top level")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = []
        for error in exc.errors(include_url=False):
            field = _format_loc(data, tuple(error["loc"]))
            message = str(error["msg"]).removeprefix("Value error, ")
            problems.append(f"{field}: {message}")
        shown = "; ".join(problems[:5]) + (f"; and {len(problems) - 5} more" if len(problems) > 5 else "")
        raise InvalidBenchmarkFile(source, shown) from None


def load_yaml_model(path: Path, model: type[ModelT]) -> ModelT:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InvalidBenchmarkFile(str(path), f"cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InvalidBenchmarkFile(str(path), "is not UTF-8 text") from None
    return parse_yaml_model(text, model, source=str(path))


def load_benchmark_spec(path: Path) -> BenchmarkSpec:
    return load_yaml_model(path, BenchmarkSpec)


def load_calibration(path: Path) -> CalibrationSpec:
    return load_yaml_model(path, CalibrationSpec)


def dump_yaml_model(model: BaseModel) -> str:
    """Deterministic YAML of a model (field order as declared, floats in repr precision)."""
    data = model.model_dump(mode="json")
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, default_flow_style=None, width=110)


def write_yaml_model(path: Path, model: BaseModel) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dump_yaml_model(model), encoding="utf-8")
