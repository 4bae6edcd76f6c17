"""Loading a benchmark folder into the database: facts, tracks, rules, versioned ground truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.benchmarks import service
from app.benchmarks.errors import BenchmarkError
from app.benchmarks.folder import read_benchmark
from app.benchmarks.repository import BenchmarkRepository
from app.models import GroundTruthArray, GroundTruthVersion, StoredFile, TrackSession
from tests.service_helpers import MAPPING_SESSION, TEST_SESSIONS, groundtruth, write_tiny_benchmark


def test_loading_creates_sessions_tracks_rules_and_ground_truth_version_1(
    db: Session, tmp_path: Path
) -> None:
    report = service.load_benchmark(db, read_benchmark(write_tiny_benchmark(tmp_path / "b")))
    db.commit()
    assert (report.created, report.gt_version, report.new_gt_version) == (True, 1, True)
    assert (report.sessions, report.sessions_with_groundtruth, report.tracks) == (3, 3, 3)
    repo = BenchmarkRepository(db)
    bench = repo.by_name("tiny")
    assert bench is not None
    assert [t.name for t in repo.tracks(bench.id)] == ["odometry", "mapping", "place-recognition"]
    odometry = repo.track_by_name(bench.id, "odometry")
    assert odometry is not None
    assert (
        odometry.max_per_day,
        odometry.max_per_month,
        odometry.min_gap_s,
        odometry.max_rejected_per_day,
    ) == (
        50,
        100,
        0.0,
        20,
    )
    assert [e.session.name for e in repo.track_entries(odometry.id)] == list(TEST_SESSIONS)
    placerec = repo.track_by_name(bench.id, "place-recognition")
    assert placerec is not None
    pairs = [
        (e.mapping_session.name if e.mapping_session else None, e.session.name) for e in placerec.entries
    ]
    assert pairs == [(MAPPING_SESSION, s) for s in TEST_SESSIONS]
    sessions = {s.name: s for s in repo.sessions(bench.id)}
    assert sessions[MAPPING_SESSION].groundtruth_public and not sessions[TEST_SESSIONS[0]].groundtruth_public
    assert sessions[TEST_SESSIONS[0]].n_frames == 200
    assert sessions[TEST_SESSIONS[0]].duration_s == pytest.approx(19.9, abs=1e-12)
    assert service.track_spec(odometry).evaluation_options().align.value == "posyaw"


def test_stored_ground_truth_reads_back_bit_exactly(db: Session, tmp_path: Path) -> None:
    service.load_benchmark(db, read_benchmark(write_tiny_benchmark(tmp_path / "b")))
    db.commit()
    repo = BenchmarkRepository(db)
    bench = repo.by_name("tiny")
    assert bench is not None
    version = repo.current_gt_version(bench.id)
    assert version is not None
    session = next(s for s in repo.sessions(bench.id) if s.name == TEST_SESSIONS[1])
    back = service.load_groundtruth(db, version.id, session.id)
    expected = groundtruth(2)
    np.testing.assert_array_equal(back.t_ns, expected.t_ns)
    np.testing.assert_allclose(back.positions, expected.positions, rtol=0, atol=1e-15)
    assert service.load_image_timestamps(db, session).tolist() == expected.t_ns.tolist()


def test_reloading_unchanged_ground_truth_keeps_the_version_and_changed_creates_a_new_one(
    db: Session, tmp_path: Path
) -> None:
    folder = write_tiny_benchmark(tmp_path / "b")
    service.load_benchmark(db, read_benchmark(folder))
    db.commit()
    again = service.load_benchmark(db, read_benchmark(folder))
    db.commit()
    assert (again.created, again.gt_version, again.new_gt_version) == (False, 1, False)
    changed = service.load_benchmark(db, read_benchmark(write_tiny_benchmark(tmp_path / "c", gt_phase=0.5)))
    db.commit()
    assert (changed.gt_version, changed.new_gt_version) == (2, True)
    versions = db.scalars(select(GroundTruthVersion).order_by(GroundTruthVersion.number)).all()
    assert [v.number for v in versions] == [1, 2]
    assert versions[0].content_hash != versions[1].content_hash
    assert db.scalar(select(func.count()).select_from(GroundTruthArray)) == 6
    assert (
        db.scalar(select(func.count()).select_from(StoredFile).where(StoredFile.kind == "groundtruth")) == 6
    )
    assert db.scalar(select(func.count()).select_from(TrackSession)) == 6  # entries rebuilt, not duplicated


def test_a_participants_public_copy_cannot_be_loaded(db: Session, tmp_path: Path) -> None:
    import yaml

    folder = write_tiny_benchmark(tmp_path / "b")
    spec = yaml.safe_load((folder / "benchmark.yaml").read_text())
    spec["public_copy"] = True
    (folder / "benchmark.yaml").write_text(yaml.safe_dump(spec))
    for name in TEST_SESSIONS:
        location, stamp = name.split("/")
        (folder / "sessions" / location / stamp / "groundtruth.txt").unlink()
    with pytest.raises(BenchmarkError, match="participant's copy"):
        service.load_benchmark(db, read_benchmark(folder))


def test_track_rules_reads_the_effective_rules_of_a_loaded_track(db: Session, tmp_path: Path) -> None:
    rules = {"max_per_day": 4, "max_per_month": 9, "min_gap_s": 30.0, "max_upload_bytes": 1000}
    service.load_benchmark(db, read_benchmark(write_tiny_benchmark(tmp_path / "b", rules=rules)))
    db.commit()
    repo = BenchmarkRepository(db)
    bench = repo.by_name("tiny")
    assert bench is not None
    odometry = repo.track_by_name(bench.id, "odometry")
    assert odometry is not None
    effective = service.track_rules(odometry)
    assert (effective.max_per_day, effective.max_per_month, effective.min_gap_s) == (4, 9, 30.0)
    assert effective.max_upload_bytes == 1000
    # Unstated rules are the spec's defaults, stored with the track; the quota columns agree.
    assert effective.max_rejected_per_day == 10 and effective.max_files == 500
    assert (odometry.max_per_day, odometry.max_per_month, odometry.min_gap_s) == (4, 9, 30.0)
    assert odometry.max_rejected_per_day == 10
