"""The sweeper's database side: lost messages are re-sent, dead workers' leases re-queued, and a
submission claimed too often ends `failed` with the reason (not counted against the user)."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy.orm import Session

from app.core.settings import Settings
from app.models import SubmissionStatus, utcnow
from app.submissions.scoring import claim_submission, score_submission
from app.submissions.service import quota_for, requeue_lost
from tests.service_helpers import make_user, submit, trajectory_archive

SETTINGS = Settings(queued_resend_s=300, lease_s=900, max_attempts=2)


def test_queued_work_whose_message_was_lost_is_resent_once_per_period(tiny: Session) -> None:
    db = tiny
    sub = submit(db, make_user(db), trajectory_archive())
    assert requeue_lost(db, utcnow(), settings=SETTINGS).resend == []  # just sent
    later = sub.last_sent_at + timedelta(seconds=301)
    assert requeue_lost(db, later, settings=SETTINGS).resend == [sub.id]
    db.commit()
    assert requeue_lost(db, later + timedelta(seconds=10), settings=SETTINGS).resend == []
    db.refresh(sub)
    assert sub.status == SubmissionStatus.QUEUED and sub.last_sent_at == later


def test_an_expired_lease_is_requeued_then_failed_after_max_attempts(tiny: Session) -> None:
    db = tiny
    user = make_user(db)
    sub = submit(db, user, trajectory_archive())
    t0 = utcnow()
    assert claim_submission(db, sub.id, worker_id="dead-1", now=t0, settings=SETTINGS) is None
    db.commit()
    assert requeue_lost(db, t0 + timedelta(seconds=899), settings=SETTINGS).resend == []  # lease alive
    t1 = t0 + timedelta(seconds=901)
    assert requeue_lost(db, t1, settings=SETTINGS).resend == [sub.id]
    db.commit()
    db.refresh(sub)
    assert (sub.status, sub.worker_id, sub.attempts) == (SubmissionStatus.QUEUED, None, 1)
    assert claim_submission(db, sub.id, worker_id="dead-2", now=t1, settings=SETTINGS) is None
    db.commit()
    result = requeue_lost(db, t1 + timedelta(seconds=901), settings=SETTINGS)
    db.commit()
    assert (result.resend, result.failed) == ([], [sub.id])
    db.refresh(sub)
    assert sub.status == SubmissionStatus.FAILED
    assert sub.error is not None and sub.error.startswith(
        "scoring did not finish after 2 attempts (last worker dead-2"
    )
    assert quota_for(db, user, "odometry").remaining_day == 50  # failed is never the user's loss
    assert score_submission(db, sub.id, worker_id="w", settings=SETTINGS).action == "skipped"


def test_a_requeued_submission_is_scored_normally_by_the_next_worker(tiny: Session) -> None:
    db = tiny
    sub = submit(db, make_user(db), trajectory_archive())
    t0 = utcnow() - timedelta(hours=1)
    claim_submission(db, sub.id, worker_id="dead", now=t0, settings=SETTINGS)
    db.commit()
    assert requeue_lost(db, utcnow(), settings=SETTINGS).resend == [sub.id]
    db.commit()
    outcome = score_submission(db, sub.id, worker_id="alive", settings=SETTINGS)
    db.commit()
    assert (outcome.action, sub.attempts) == ("scored", 2)
