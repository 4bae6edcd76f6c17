"""Which submissions a re-score re-queues (DESIGN §6): scored ones lacking results for the current
versions (all scored ones with force) and failed ones; never rejected, cancelled or withdrawn ones."""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path

import pytest
from sqlalchemy.orm import Session

from app.benchmarks.naming import session_to_filename
from app.core.queue import TaskBuffer
from app.core.settings import Settings
from app.models import Submission, SubmissionStatus, utcnow
from app.submissions.scoring import claim_submission, score_submission
from app.submissions.service import request_rescore, withdraw
from tests.service_helpers import (
    TEST_SESSIONS,
    estimate_text,
    load_tiny,
    make_user,
    submit,
    trajectory_archive,
    zip_archive,
)


def fail(db: Session, sub_id: int) -> None:
    """Make `sub_id` `failed` as the system does: its worker dies, the next claim has no attempts left."""
    settings = Settings(max_attempts=1, lease_s=60)
    t0 = utcnow()
    assert claim_submission(db, sub_id, worker_id="dead", now=t0, settings=settings) is None
    db.commit()
    outcome = claim_submission(db, sub_id, worker_id="w", now=t0 + timedelta(seconds=61), settings=settings)
    db.commit()
    assert outcome is not None and outcome.action == "failed"


def one_of_each(db: Session) -> dict[str, Submission]:
    user = make_user(db)
    subs = {name: submit(db, user, trajectory_archive(), method=name) for name in ("scored", "withdrawn")}
    bad = zip_archive(
        {
            session_to_filename(TEST_SESSIONS[0]): estimate_text(1),
            session_to_filename(TEST_SESSIONS[1]): "1.0 2.0 not-a-number\n",
        }
    )
    subs["rejected"] = submit(db, user, bad, method="rejected")
    subs["cancelled"] = submit(db, user, trajectory_archive(), method="cancelled")
    subs["failed"] = submit(db, user, trajectory_archive(), method="failed")
    for name in ("scored", "withdrawn", "rejected"):
        score_submission(db, subs[name].id, worker_id="w")
        db.commit()
    withdraw(db, subs["withdrawn"].id, user)
    withdraw(db, subs["cancelled"].id, user)
    db.commit()
    fail(db, subs["failed"].id)
    for sub in subs.values():
        db.refresh(sub)
    assert {name: sub.status for name, sub in subs.items()} == {
        "scored": "scored",
        "withdrawn": "withdrawn",
        "rejected": "rejected",
        "cancelled": "cancelled",
        "failed": "failed",
    }
    return subs


def test_rescore_without_a_version_change_requeues_only_failed_work_and_never_rejected_uploads(
    tiny: Session,
) -> None:
    db = tiny
    subs = one_of_each(db)
    rejected_error = subs["rejected"].error
    assert rejected_error == f"{session_to_filename(TEST_SESSIONS[1])}:1: expected 8 columns, found 3"
    tasks = TaskBuffer()
    assert request_rescore(db, tasks) == [subs["failed"].id]
    db.commit()
    assert tasks.pending == [("scoring.score_submission", [subs["failed"].id])]
    assert score_submission(db, subs["failed"].id, worker_id="w").action == "scored"
    db.commit()
    for _ in range(2):  # and again: nothing left to do, however often the host runs it
        assert request_rescore(db, TaskBuffer()) == []
        db.commit()
    db.refresh(subs["rejected"])
    assert (subs["rejected"].status, subs["rejected"].error) == ("rejected", rejected_error)


def test_forced_rescore_requeues_scored_and_failed_but_not_rejected_cancelled_or_withdrawn(
    tiny: Session, tmp_path: Path
) -> None:
    db = tiny
    subs = one_of_each(db)
    load_tiny(db, tmp_path / "bench2", gt_phase=0.02)
    queued = request_rescore(db, TaskBuffer(), force=True)
    db.commit()
    assert queued == [subs["scored"].id, subs["failed"].id]
    for sub in subs.values():
        db.refresh(sub)
    assert {name: sub.status for name, sub in subs.items()} == {
        "scored": SubmissionStatus.QUEUED,
        "withdrawn": SubmissionStatus.WITHDRAWN,
        "rejected": SubmissionStatus.REJECTED,
        "cancelled": SubmissionStatus.CANCELLED,
        "failed": SubmissionStatus.QUEUED,
    }
    assert (subs["scored"].attempts, subs["failed"].attempts) == (0, 0)


def test_an_entry_being_rescored_can_still_be_published_a_rejected_one_cannot(tiny: Session) -> None:
    from app.leaderboard.service import leaderboard
    from app.submissions.exceptions import InvalidTransition
    from app.submissions.service import publish

    db = tiny
    subs = one_of_each(db)
    user = subs["scored"].user
    assert request_rescore(db, TaskBuffer(), force=True) == [subs["scored"].id, subs["failed"].id]
    db.commit()
    assert publish(db, subs["scored"].id, user).published is True
    db.commit()
    board = leaderboard(db, "odometry")
    assert [(e["submission_id"], e["status"], e["rescoring"]) for e in board["entries"]] == [
        (subs["scored"].id, "queued", True)
    ]
    with pytest.raises(InvalidTransition, match="only scored submissions can be published"):
        publish(db, subs["failed"].id, user)  # queued again, but it never had results
    with pytest.raises(InvalidTransition, match="is rejected"):
        publish(db, subs["rejected"].id, user)
    db.rollback()
