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
from app.submissions.service import create_submission, quota_for, withdraw
from tests.service_helpers import load_tiny, make_user, submit, trajectory_archive


def _set_rules(db: Session, **rules: object) -> None:
    db.execute(update(Track).values(**rules))
    db.commit()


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
    assert quota_for(db, user, "odometry").allowed_now
    after_gap = submit(db, user, trajectory_archive())
    assert after_gap.status == SubmissionStatus.QUEUED
    assert db.scalar(select(func.count()).select_from(Submission)) == 2


def test_failed_and_cancelled_submissions_do_not_count_but_rejected_ones_have_their_own_quota(
    tiny: Session,
) -> None:
    db = tiny
    _set_rules(db, max_per_day=1, max_rejected_per_day=1, min_gap_s=None)
    user = make_user(db)
    first = submit(db, user, trajectory_archive())
    _fail(db, first.id)
    assert quota_for(db, user, "odometry").remaining_day == 1  # a system fault is never the user's loss
    taken_back = submit(db, user, trajectory_archive())
    assert quota_for(db, user, "odometry").remaining_day == 0
    assert withdraw(db, taken_back.id, user).status == SubmissionStatus.CANCELLED
    db.commit()
    assert quota_for(db, user, "odometry").remaining_day == 1  # cancelled while queued: not charged
    second = submit(db, user, trajectory_archive())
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
    accepted = [submit(db, admin, trajectory_archive(), method=f"baseline-{i}") for i in range(3)]
    assert [s.status for s in accepted] == [SubmissionStatus.QUEUED] * 3
    assert db.scalar(select(func.count()).select_from(Submission)) == 3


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


def _fail(db: Session, sub_id: int) -> None:
    """`failed` as the system makes it: the worker dies, the next claim finds no attempts left."""
    from app.submissions.scoring import claim_submission

    settings = Settings(max_attempts=1, lease_s=60)
    t0 = utcnow()
    assert claim_submission(db, sub_id, worker_id="dead", now=t0, settings=settings) is None
    db.commit()
    outcome = claim_submission(db, sub_id, worker_id="w", now=t0 + timedelta(seconds=61), settings=settings)
    db.commit()
    assert outcome is not None and outcome.action == "failed"


def test_a_rescore_never_uses_up_quota_or_min_gap_and_a_failed_rescore_gives_none_back(
    tiny: Session, tmp_path: Path
) -> None:
    from app.submissions.scoring import score_submission
    from app.submissions.service import request_rescore

    db = tiny
    _set_rules(db, max_per_day=2, max_per_month=5, min_gap_s=600.0)
    user = make_user(db)
    faulted = submit(db, user, trajectory_archive(), method="faulted")
    _fail(db, faulted.id)  # a system fault: not the user's loss, not even for the min gap
    fresh = quota_for(db, user, "odometry")
    assert (fresh.remaining_day, fresh.remaining_month, fresh.allowed_now) == (2, 5, True)

    assert request_rescore(db, TaskBuffer()) == [faulted.id]  # the host retries it
    db.commit()
    during = quota_for(db, user, "odometry")
    assert (during.remaining_day, during.remaining_month, during.allowed_now) == (2, 5, True)
    assert score_submission(db, faulted.id, worker_id="w2").action == "scored"
    db.commit()
    scored = quota_for(db, user, "odometry")
    assert (scored.remaining_day, scored.remaining_month, scored.allowed_now) == (2, 5, True)

    # The user's own upload counts, by its upload time, whatever a later re-score does to it.
    mine = submit(db, user, trajectory_archive(), method="mine")
    assert score_submission(db, mine.id, worker_id="w").action == "scored"
    db.commit()
    load_tiny(db, tmp_path / "bench2", gt_phase=0.02)
    _set_rules(db, max_per_day=2, max_per_month=5, min_gap_s=600.0)  # loading resets the rules
    assert request_rescore(db, TaskBuffer(), force=True) == [faulted.id, mine.id]
    db.commit()
    _fail(db, mine.id)  # the re-score hits a system fault: the upload still counted
    after = quota_for(db, user, "odometry")
    assert (after.remaining_day, after.remaining_month) == (1, 4)
    assert after.next_allowed_at == mine.created_at + timedelta(seconds=600)


def test_refused_uploads_count_against_the_rejected_quota_and_then_uploads_get_429(tiny: Session) -> None:
    from app.models import RuleEvent
    from app.submissions.exceptions import InvalidArchive, UploadTooLarge

    db = tiny
    _set_rules(db, max_per_day=10, max_rejected_per_day=2, min_gap_s=None)
    user = make_user(db)

    def refused(content: bytes, settings: Settings) -> InvalidArchive | UploadTooLarge:
        with pytest.raises((InvalidArchive, UploadTooLarge)) as info:
            submit(db, user, content, settings=settings)
        db.rollback()
        error = info.value
        assert isinstance(error, InvalidArchive | UploadTooLarge)
        # What the request dependency does with an expected error: store its audit rows anyway.
        db.add_all(error.audit)
        db.commit()
        return error

    not_a_zip = refused(b"no zip here", Settings())
    assert (not_a_zip.status_code, not_a_zip.code) == (422, "invalid_archive")
    assert quota_for(db, user, "odometry").remaining_rejected_day == 1
    too_large = refused(trajectory_archive(), Settings(max_upload_bytes=1000))
    assert (too_large.status_code, too_large.code) == (413, "upload_too_large")
    status = quota_for(db, user, "odometry")
    assert (status.remaining_rejected_day, status.remaining_day, status.allowed_now) == (0, 10, False)
    events = db.scalars(select(RuleEvent).where(RuleEvent.kind == "upload_refused")).all()
    assert [(e.user_id, e.detail.split(":")[0]) for e in events] == [
        (user.id, "invalid_archive"),
        (user.id, "upload_too_large"),
    ]
    with pytest.raises(QuotaExceeded, match="2 rejected uploads per 24 h") as info:
        submit(db, user, trajectory_archive())  # even a good upload waits for the window
    db.rollback()
    first = events[0].created_at
    expected_wait = (first + timedelta(days=1) - utcnow()).total_seconds()
    assert abs(info.value.retry_after_s - expected_wait) <= 2
    # The window slides: once the first refusal is older than 24 h, one upload is allowed again.
    older = first - timedelta(days=1)
    db.execute(update(RuleEvent).where(RuleEvent.id == events[0].id).values(created_at=older))
    db.commit()
    assert quota_for(db, user, "odometry").remaining_rejected_day == 1
    submit(db, user, trajectory_archive())
