"""Quota and rules (DESIGN §6): limits per rolling day/month, minimum gap, rejected quota; atomic
under concurrent uploads on PostgreSQL (row lock) and SQLite (BEGIN IMMEDIATE)."""

from __future__ import annotations

import io
import threading
from datetime import timedelta
from pathlib import Path

import pytest
from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from app.core.db import Database, lock_for_write
from app.core.queue import TaskBuffer
from app.core.settings import Settings
from app.models import Submission, SubmissionStatus, Track, utcnow
from app.submissions.exceptions import QuotaExceeded
from app.submissions.schemas import SubmissionCreate
from app.submissions.service import create_submission, quota_for
from tests.service_helpers import load_tiny, make_user, submit, trajectory_archive


def _set_rules(db: Session, **rules: object) -> None:
    db.execute(update(Track).values(**rules))
    db.commit()


@pytest.fixture
def tiny(db: Session, tmp_path: Path) -> Session:
    load_tiny(db, tmp_path / "bench")
    return db


def test_daily_limit_refuses_with_retry_after_until_the_oldest_leaves_the_window(tiny: Session) -> None:
    db = tiny
    _set_rules(db, max_per_day=2, min_gap_s=None)
    user = make_user(db)
    first = submit(db, user, trajectory_archive())
    submit(db, user, trajectory_archive())
    with pytest.raises(QuotaExceeded) as info:
        submit(db, user, trajectory_archive())
    db.rollback()
    error = info.value
    assert error.status_code == 429
    expected_wait = (first.created_at + timedelta(days=1) - utcnow()).total_seconds()
    assert abs(error.retry_after_s - expected_wait) <= 2
    assert error.headers["Retry-After"] == str(error.retry_after_s)
    assert error.headers["X-Quota-Remaining-Day"] == "0"
    assert "2 submissions per 24 h" in error.detail
    status = quota_for(db, user, "odometry")
    assert status.remaining_day == 0 and status.next_allowed_at == first.created_at + timedelta(days=1)
    # Another track has its own quota; another user too.
    submit(db, user, trajectory_archive(), track="mapping")
    submit(db, make_user(db, "bob"), trajectory_archive())


def test_minimum_gap_between_submissions(tiny: Session) -> None:
    db = tiny
    _set_rules(db, min_gap_s=600.0)
    user = make_user(db)
    last = submit(db, user, trajectory_archive())
    with pytest.raises(QuotaExceeded, match="one submission every 600 s") as info:
        submit(db, user, trajectory_archive())
    db.rollback()
    assert 598 <= info.value.retry_after_s <= 600
    db.execute(update(Submission).values(created_at=last.created_at - timedelta(seconds=601)))
    db.commit()
    submit(db, user, trajectory_archive())


def test_failed_and_cancelled_submissions_do_not_count_but_rejected_ones_have_their_own_quota(
    tiny: Session,
) -> None:
    db = tiny
    _set_rules(db, max_per_day=1, max_rejected_per_day=1, min_gap_s=None)
    user = make_user(db)
    first = submit(db, user, trajectory_archive())
    db.execute(
        update(Submission).where(Submission.id == first.id).values(status=SubmissionStatus.FAILED.value)
    )
    db.commit()
    second = submit(db, user, trajectory_archive())  # a system fault is never the user's loss
    db.execute(
        update(Submission).where(Submission.id == second.id).values(status=SubmissionStatus.REJECTED.value)
    )
    db.commit()
    with pytest.raises(QuotaExceeded, match="1 rejected uploads per 24 h"):
        submit(db, user, trajectory_archive())
    db.rollback()
    assert quota_for(db, user, "odometry").remaining_day == 1


def test_admins_are_exempt_so_baselines_can_be_submitted(tiny: Session) -> None:
    db = tiny
    _set_rules(db, max_per_day=1, min_gap_s=3600.0)
    admin = make_user(db, "host", admin=True)
    for i in range(3):
        submit(db, admin, trajectory_archive(), method=f"baseline-{i}")


@pytest.mark.parametrize("n_threads", [8])
def test_concurrent_uploads_cannot_exceed_the_daily_limit(
    tiny: Session, database: Database, n_threads: int
) -> None:
    db = tiny
    limit = 3
    _set_rules(db, max_per_day=limit, max_per_month=limit, min_gap_s=None)
    user = make_user(db)
    content = trajectory_archive()
    barrier = threading.Barrier(n_threads)
    outcomes: list[str] = []
    lock = threading.Lock()

    def one(i: int) -> None:
        session = database.session_factory()
        try:
            lock_for_write(session)  # what the request dependency does for every POST
            barrier.wait()
            create_submission(
                session,
                TaskBuffer(),
                Settings(),
                session.merge(user),
                SubmissionCreate(track="odometry", method_name=f"m{i}"),
                io.BytesIO(content),
                "r.zip",
            )
            session.commit()
            result = "accepted"
        except QuotaExceeded:
            session.rollback()
            result = "refused"
        except Exception as exc:
            session.rollback()
            result = f"error {type(exc).__name__}: {exc}"
        finally:
            session.close()
        with lock:
            outcomes.append(result)

    if database.url.startswith("sqlite"):
        # BEGIN IMMEDIATE blocks in the driver; start the threads without the barrier's rendezvous.
        barrier = threading.Barrier(1)
    threads = [threading.Thread(target=one, args=(i,)) for i in range(n_threads)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert sorted(outcomes) == ["accepted"] * limit + ["refused"] * (n_threads - limit)
    db.rollback()
    assert db.scalar(select(func.count()).select_from(Submission)) == limit
