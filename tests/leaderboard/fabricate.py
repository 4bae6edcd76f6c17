"""Many leaderboard entries without scoring each one: submissions with stored aggregate results,
for read-path tests and `bench/bench_read.py`. The results are synthetic; ranking and reading them
is what is under test."""

from __future__ import annotations

import random
from datetime import UTC, datetime, timedelta

from sqlalchemy import insert, select
from sqlalchemy.orm import Session

from app.accounts.service import create_user
from app.benchmarks.repository import BenchmarkRepository
from app.models import AggregateResult, Method, StoredFile, Submission, Track
from app.scoring import SCORER_VERSION
from app.submissions import standings

SETTINGS = ("mono", "stereo", "mono+IMU", "stereo+IMU", "wheel")
T0 = datetime(2026, 1, 1, tzinfo=UTC)


def fabricate_entries(db: Session, track_name: str, n: int, *, seed: int = 7, users: int = 20) -> list[int]:
    """`n` published, scored submissions on `track_name` (odometry-style metrics), spread over
    `users` owners with one method each per setting; returns their ids in upload order. Commits."""
    rng = random.Random(seed)
    track = db.scalars(select(Track).where(Track.name == track_name)).one()
    version = BenchmarkRepository(db).current_gt_version(track.benchmark_id)
    assert version is not None
    archive = StoredFile(
        kind="upload",
        filename="fabricated.zip",
        media_type="application/zip",
        compression="none",
        size_bytes=0,
        stored_bytes=0,
        sha256="0" * 64,
        data=b"",
    )
    db.add(archive)
    owners = [
        create_user(db, f"fab{seed}u{i}", f"fab{seed}u{i}@example.org", "password-123") for i in range(users)
    ]
    methods = []
    for owner in owners:
        for setting in SETTINGS:
            method = Method(
                user_id=owner.id, name=f"{owner.name}-{setting}", setting=setting, hardware="1 core"
            )
            db.add(method)
            methods.append(method)
    db.flush()
    sub_rows = []
    for i in range(n):
        method = methods[i % len(methods)]
        sub_rows.append(
            {
                "user_id": method.user_id,
                "method_id": method.id,
                "track_id": track.id,
                "status": "scored",
                "format": "tum",
                "archive_file_id": archive.id,
                "archive_filename": "fabricated.zip",
                "manifest": {},
                "published": True,
                "created_at": T0 + timedelta(seconds=i),
                "published_at": T0 + timedelta(seconds=i),
            }
        )
    ids = list(db.scalars(insert(Submission).returning(Submission.id), sub_rows))
    agg_rows = []
    for i, submission_id in enumerate(ids):
        t_err = round(rng.uniform(0.5, 5.0), 6)
        complete = rng.random() > 0.05
        agg_rows.append(
            {
                "submission_id": submission_id,
                "gt_version_id": version.id,
                "scorer_version": SCORER_VERSION,
                "complete": complete,
                "n_sessions": 2,
                "n_failed": 0 if complete else 1,
                "rank_value": t_err,
                "metrics": {
                    "t_err_pct": t_err,
                    "r_err_deg_per_m": round(t_err / 100, 6),
                    "ate_rmse_m": round(rng.uniform(0.05, 3.0), 6),
                    "rte_m": 0.1,
                    "rre_deg": 0.5,
                    "length_ref_m": 100.0,
                    "length_est_m": 100.0 + i % 3,
                    "coverage": 1.0,
                },
                "created_at": T0 + timedelta(seconds=i),
            }
        )
    db.execute(insert(AggregateResult), agg_rows)
    standings.rebuild_track(db, track)
    db.commit()
    return ids
