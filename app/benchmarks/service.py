"""Loading a benchmark folder into the database, and reading the loaded ground truth back.

`load_benchmark(db, folder)` upserts the benchmark's public facts, its sessions and tracks (with
their rules), keeps each session's image timestamps and wheel odometry for scoring, and stores the
hidden ground truth as a *version*: the SHA-256 over every session's ground-truth arrays (sessions in
name order; t_ns, positions, quat_xyzw as little-endian int64/float64 bytes). A hash equal to the
current version's reuses it; a different one creates version `number + 1`, which becomes current.
Unchanged per-session arrays are shared between versions (the same stored file).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from app.benchmarks.errors import BenchmarkError
from app.benchmarks.exceptions import NoBenchmark, TrackNotFound
from app.benchmarks.folder import BenchmarkFolder
from app.benchmarks.repository import BenchmarkRepository
from app.benchmarks.spec import BenchmarkSpec, RulesSpec, SessionSpec, TrackKind, TrackSpec
from app.core import storage
from app.models import (
    Benchmark,
    BenchmarkSession,
    GroundTruthArray,
    GroundTruthVersion,
    StoredFile,
    Track,
    TrackSession,
    utcnow,
)
from app.scoring.trajectory import Trajectory


@dataclass(frozen=True)
class LoadReport:
    benchmark_id: int
    name: str
    created: bool
    gt_version: int
    new_gt_version: bool
    sessions: int
    sessions_with_groundtruth: int
    tracks: int

    def summary(self) -> str:
        what = "created" if self.created else "updated"
        gt = "new" if self.new_gt_version else "unchanged"
        return (
            f"benchmark {self.name!r} {what}: {self.sessions} sessions "
            f"({self.sessions_with_groundtruth} with ground truth), {self.tracks} tracks; "
            f"ground truth version {self.gt_version} ({gt})"
        )


def trajectory_arrays(traj: Trajectory) -> dict[str, np.ndarray[Any, Any]]:
    return {
        "t_ns": np.ascontiguousarray(traj.t_ns, dtype="<i8"),
        "positions": np.ascontiguousarray(traj.positions, dtype="<f8"),
        "quat_xyzw": np.ascontiguousarray(traj.quat_xyzw, dtype="<f8"),
    }


def arrays_trajectory(arrays: dict[str, np.ndarray[Any, Any]]) -> Trajectory:
    return Trajectory.create(arrays["t_ns"], arrays["positions"], arrays["quat_xyzw"])


def groundtruth_hash(per_session: dict[str, dict[str, np.ndarray[Any, Any]]]) -> str:
    """SHA-256 over the sessions' ground-truth arrays, name-ordered (the version's content hash)."""
    digest = hashlib.sha256()
    for name in sorted(per_session):
        digest.update(name.encode("utf-8") + b"\0")
        for key in ("t_ns", "positions", "quat_xyzw"):
            array = per_session[name][key]
            digest.update(f"{key}:{array.shape}".encode())
            digest.update(array.tobytes())
    return digest.hexdigest()


def _store_shared(
    db: Session, arrays: dict[str, np.ndarray[Any, Any]], *, kind: str, filename: str
) -> StoredFile:
    content = storage.arrays_to_npz(arrays)
    existing = storage.find_identical(db, kind=kind, sha256=hashlib.sha256(content).hexdigest())
    if existing is not None:
        return existing
    return storage.store_bytes(db, content, kind=kind, filename=filename, media_type="application/x-npz")


def _rules_columns(spec: BenchmarkSpec, track: TrackSpec) -> dict[str, Any]:
    rules = spec.rules_for(track)
    return {
        "max_per_day": rules.max_per_day,
        "max_per_month": rules.max_per_month,
        "min_gap_s": rules.min_gap_s,
        "max_rejected_per_day": rules.max_rejected_per_day,
    }


def _track_spec_json(spec: BenchmarkSpec, track: TrackSpec) -> dict[str, Any]:
    data: dict[str, Any] = track.model_dump(mode="json")
    data["rules"] = spec.rules_for(track).model_dump(mode="json")
    return data


def load_benchmark(db: Session, folder: BenchmarkFolder) -> LoadReport:
    """Put `folder` into the database (see the module docstring). Flushes; the caller commits."""
    spec = folder.spec
    if spec.public_copy:
        raise BenchmarkError(
            f"{folder.spec_path}: this is a participant's copy (public_copy: true) without the hidden "
            "ground truth; load the host's full benchmark folder"
        )
    folder.validate()
    repo = BenchmarkRepository(db)
    benchmark = repo.by_name(spec.name)
    created = benchmark is None
    public = spec.model_dump(mode="json")
    if benchmark is None:
        benchmark = repo.add(
            Benchmark(name=spec.name, version=spec.version, description=spec.description, public_spec=public)
        )
    else:
        benchmark.version = spec.version
        benchmark.description = spec.description
        benchmark.public_spec = public
        benchmark.updated_at = utcnow()

    existing = {s.name: s for s in repo.sessions(benchmark.id)}
    sessions: dict[str, BenchmarkSession] = {}
    gt_arrays: dict[str, dict[str, np.ndarray[Any, Any]]] = {}
    for session_spec in spec.sessions:
        name = session_spec.name
        stamps = folder.image_timestamps(name)
        odometry = folder.odometry(name)
        row = existing.get(name) or BenchmarkSession(benchmark_id=benchmark.id, name=name)
        row.location = session_spec.location
        row.split = session_spec.split.value
        row.role = session_spec.role.value
        row.groundtruth_public = session_spec.split.value == "train"
        row.n_frames = int(stamps.shape[0])
        row.duration_s = float((stamps[-1] - stamps[0]) / 1e9) if stamps.shape[0] > 1 else 0.0
        row.facts = session_spec.model_dump(mode="json")
        safe = name.replace("/", "__")
        row.timestamps_file_id = _store_shared(
            db, {"t_ns": np.ascontiguousarray(stamps, dtype="<i8")}, kind="timestamps", filename=f"{safe}.npz"
        ).id
        row.odometry_file_id = _store_shared(
            db, trajectory_arrays(odometry), kind="odometry", filename=f"{safe}.npz"
        ).id
        if folder.has_groundtruth(name):
            gt = folder.groundtruth(name)
            gt_arrays[name] = trajectory_arrays(gt)
            row.length_m = float(gt.path_length_m())
        else:
            row.length_m = float(session_spec.length_m or odometry.path_length_m())
        db.add(row)
        sessions[name] = row
    db.flush()

    current = repo.current_gt_version(benchmark.id)
    content_hash = groundtruth_hash(gt_arrays)
    new_version = current is None or current.content_hash != content_hash
    if new_version:
        version = GroundTruthVersion(
            benchmark_id=benchmark.id,
            number=(current.number + 1) if current is not None else 1,
            content_hash=content_hash,
            created_at=utcnow(),
        )
        db.add(version)
        db.flush()
        for name, arrays in gt_arrays.items():
            stored = _store_shared(db, arrays, kind="groundtruth", filename=f"{name.replace('/', '__')}.npz")
            db.add(
                GroundTruthArray(gt_version_id=version.id, session_id=sessions[name].id, file_id=stored.id)
            )
    else:
        assert current is not None
        version = current

    existing_tracks = {t.name: t for t in repo.tracks(benchmark.id)}
    for track_spec in spec.tracks:
        track = existing_tracks.get(track_spec.name) or Track(benchmark_id=benchmark.id, name=track_spec.name)
        track.kind = track_spec.kind.value
        track.title = track_spec.title or track_spec.name
        track.spec = _track_spec_json(spec, track_spec)
        for column, value in _rules_columns(spec, track_spec).items():
            setattr(track, column, value)
        db.add(track)
        db.flush()
        for entry in list(track.entries):
            db.delete(entry)
        db.flush()
        if track_spec.kind is TrackKind.PLACE_RECOGNITION:
            pairs = spec.placerec_pairs(track_spec)
        else:
            pairs = tuple((None, name) for name in spec.track_sessions(track_spec))  # type: ignore[misc]
        for position, (mapping, name) in enumerate(pairs):
            missing = [n for n in (name, mapping) if n is not None and n not in gt_arrays]
            if missing:
                raise BenchmarkError(
                    f"{folder.spec_path}: track {track_spec.name!r} scores session {missing[0]!r}, "
                    "which has no ground truth in this folder"
                )
            db.add(
                TrackSession(
                    track_id=track.id,
                    session_id=sessions[name].id,
                    mapping_session_id=sessions[mapping].id if mapping is not None else None,
                    position=position,
                )
            )
    db.flush()
    db.expire(benchmark)
    return LoadReport(
        benchmark_id=benchmark.id,
        name=spec.name,
        created=created,
        gt_version=version.number,
        new_gt_version=new_version,
        sessions=len(sessions),
        sessions_with_groundtruth=len(gt_arrays),
        tracks=len(spec.tracks),
    )


def current_benchmark(db: Session) -> Benchmark:
    """The hosted benchmark; `NoBenchmark` (404) before the host has loaded one."""
    benchmark = BenchmarkRepository(db).the_only()
    if benchmark is None:
        raise NoBenchmark("no benchmark is loaded yet (host: `drivebench dataset load BENCH`)")
    return benchmark


def get_track(db: Session, name: str) -> Track:
    """The hosted benchmark's track `name`; `TrackNotFound` (404) names the tracks there are."""
    benchmark = current_benchmark(db)
    track = BenchmarkRepository(db).track_by_name(benchmark.id, name)
    if track is None:
        known = ", ".join(t.name for t in BenchmarkRepository(db).tracks(benchmark.id)) or "none"
        raise TrackNotFound(f"no track {name!r} (tracks: {known})")
    return track


def track_session_names(db: Session, track: Track) -> list[str]:
    """The sessions a submission to `track` must hold a file for, in track order."""
    return [entry.session.name for entry in BenchmarkRepository(db).track_entries(track.id)]


def track_spec(track: Track) -> TrackSpec:
    """The track's protocol as loaded (benchmark.yaml entry with its effective rules)."""
    return TrackSpec.model_validate(track.spec)


def track_rules(track: Track) -> RulesSpec:
    """The track's effective rules as loaded: benchmark.yaml's `rules`, or the track's own override
    (`BenchmarkSpec.rules_for`). The one way to read a loaded track's rules; the quota columns on
    `Track` are copies of the same values for the quota's queries."""
    return RulesSpec.model_validate(track.spec.get("rules") or {})


def shows_groundtruth(session: BenchmarkSession) -> bool:
    """Whether figures may draw this session's ground truth (`SessionSpec.shows_groundtruth`, from
    the session's benchmark.yaml entry as loaded). A row whose entry no longer validates is treated
    as hidden: the safe answer."""
    try:
        return SessionSpec.model_validate(session.facts).shows_groundtruth
    except ValueError:
        return False


def load_groundtruth(db: Session, gt_version_id: int, session_id: int) -> Trajectory:
    """Hidden ground truth of one session in one version (for the scorer only, never for responses)."""
    row = BenchmarkRepository(db).gt_array(gt_version_id, session_id)
    if row is None:
        raise LookupError(f"no ground truth for session {session_id} in version {gt_version_id}")
    return arrays_trajectory(storage.read_arrays(db, row.file_id))


def load_image_timestamps(db: Session, session: BenchmarkSession) -> np.ndarray[Any, Any]:
    if session.timestamps_file_id is None:
        raise LookupError(f"session {session.name} has no stored image timestamps")
    return storage.read_arrays(db, session.timestamps_file_id)["t_ns"]


def load_odometry(db: Session, session: BenchmarkSession) -> Trajectory:
    if session.odometry_file_id is None:
        raise LookupError(f"session {session.name} has no stored odometry")
    return arrays_trajectory(storage.read_arrays(db, session.odometry_file_id))
