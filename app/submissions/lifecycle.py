"""The submission lifecycle (DESIGN §6): the only code that moves a submission between states.

```
            accept            claim              mark_scored
 (upload) ─────────▶ queued ─────────▶ running ─────────────▶ scored
                       ▲  ▲               │ │ │                 │
          requeue      │  │  reject       │ │ └─ fail ─▶ failed │ request_rescore
 (lease expired) ──────┘  │  ◀────────────┘ │             │     │ (scored, failed)
                          │     rejected ◀──┘             ▼     ▼
                          └──────────────────────────── queued again
 withdraw: queued/running → cancelled, finished → withdrawn
```

Every transition writes its rule event (`RuleEventKind`) in the same transaction, flushes and never
commits (the caller's unit of work does). Functions that take a submission id lock its row
(`SELECT ... FOR UPDATE` on PostgreSQL; on SQLite the caller holds the write lock, see
`app.core.db.lock_for_write`); functions that take a `Submission` expect it already locked.

The lease: a worker that claims a submission holds it until `lease_expires_at`; the sweeper puts a
`running` submission whose lease expired back to `queued` (`requeue`) or, after `max_attempts`
claims, fails it. A worker writes results only while it still holds the lease (`held_lease`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy.orm import Session

from app.benchmarks.repository import BenchmarkRepository
from app.core.settings import Settings
from app.models import (
    ACTIVE_STATUSES,
    RuleEvent,
    RuleEventKind,
    Submission,
    SubmissionStatus,
)
from app.scoring import SCORER_VERSION
from app.submissions.repository import SubmissionRepository

log = logging.getLogger(__name__)

#: Statuses a scoring message leaves alone (it explains why in the outcome).
_NOTHING_TO_DO = (
    SubmissionStatus.CANCELLED,
    SubmissionStatus.WITHDRAWN,
    SubmissionStatus.REJECTED,
    SubmissionStatus.FAILED,
)


@dataclass(frozen=True)
class ScoreOutcome:
    """What one scoring call did. `action`: scored | rejected | failed | already-scored | busy |
    skipped | missing | lease-lost."""

    submission_id: int
    status: str | None
    action: str
    error: str | None = None
    gt_version: int | None = None
    scorer_version: str = SCORER_VERSION
    sessions: int = 0
    failed_sessions: int = 0


def record_event(
    db: Session, submission: Submission, kind: RuleEventKind, detail: str, now: datetime
) -> None:
    """Add a rule event about `submission` (the transitions below; moderation, which is not one)."""
    SubmissionRepository(db).add_event(
        RuleEvent(
            user_id=submission.user_id,
            track_id=submission.track_id,
            submission_id=submission.id,
            kind=kind.value,
            detail=detail,
            created_at=now,
        )
    )


def _lease_until(settings: Settings, now: datetime) -> datetime:
    return now + timedelta(seconds=settings.lease_s)


# ---- upload ----------------------------------------------------------------------------------------


def accept(db: Session, submission: Submission, now: datetime) -> Submission:
    """A new, checked upload enters the queue: `queued`, its task counted as sent now. Adds the row."""
    submission.status = SubmissionStatus.QUEUED
    submission.attempts = 0
    submission.queued_at = now
    submission.last_sent_at = now
    SubmissionRepository(db).add(submission)
    record_event(db, submission, RuleEventKind.ACCEPTED, "", now)
    return submission


# ---- the worker's lease ----------------------------------------------------------------------------


def _task_and_retry(identity: str) -> tuple[str, int] | None:
    """(task id, retry number) of a worker identity `<node>/<pid>/<task id>#<retry>`, if it has them."""
    task, sep, retry = identity.rsplit("/", 1)[-1].rpartition("#")
    if not sep or not retry.isdigit():
        return None
    return task, int(retry)


def take_over_lease(db: Session, submission_id: int, identity: str, now: datetime) -> bool:
    """If the submission is `running` under an earlier run of this same task that ended in a
    transient fault (same task id, lower retry number), hand its lease to `identity`; True when it
    did. Call inside the claim transaction, before `claim`.

    A redelivery of the same message (same task id *and* retry number: its worker died, e.g.
    killed by the OOM killer) does not take over: the lease must expire and the sweeper count the
    attempt, or a submission that kills its worker would be redelivered forever."""
    mine = _task_and_retry(identity)
    submission = SubmissionRepository(db).get_for_update(submission_id)
    if mine is None or submission is None or submission.status != SubmissionStatus.RUNNING:
        return False
    previous = submission.worker_id or ""
    holder = _task_and_retry(previous)
    if holder is None or holder[0] != mine[0] or holder[1] >= mine[1]:
        return False
    submission.worker_id = identity
    record_event(db, submission, RuleEventKind.LEASE_TAKEN_OVER, f"from {previous} to {identity}", now)
    db.flush()
    return True


def claim(
    db: Session, submission_id: int, *, worker_id: str, now: datetime, settings: Settings
) -> ScoreOutcome | None:
    """Claim the submission for `worker_id` (`running`, lease, `attempts + 1`); None when claimed
    (or already held by this worker, whose lease is then renewed), otherwise the outcome that says
    why there is nothing to do. A submission claimed `max_attempts` times already is `failed`."""
    repo = SubmissionRepository(db)
    submission = repo.get_for_update(submission_id)
    if submission is None:
        return ScoreOutcome(submission_id, None, "missing", f"no submission {submission_id}")
    status = submission.status
    if status in _NOTHING_TO_DO:
        return ScoreOutcome(submission_id, status, "skipped", submission.error)
    if status == SubmissionStatus.SCORED:
        # Scored entries are re-scored only through `request_rescore`, which puts them back in
        # `queued`; a late duplicate message must not re-run (or fail) a finished submission.
        version = BenchmarkRepository(db).current_gt_version(submission.track.benchmark_id)
        current = repo.aggregate(submission.id, version.id, SCORER_VERSION) if version is not None else None
        note = None if current is not None else "results are for an older version; request a rescore"
        number = version.number if version is not None else None
        return ScoreOutcome(submission_id, status, "already-scored", note, gt_version=number)
    if status == SubmissionStatus.RUNNING:
        if submission.worker_id == worker_id:
            submission.lease_expires_at = _lease_until(settings, now)
            return None
        if submission.lease_expires_at is not None and submission.lease_expires_at > now:
            return ScoreOutcome(submission_id, status, "busy", f"running on {submission.worker_id}")
    if submission.attempts >= settings.max_attempts:
        fail(db, submission, f"scoring was attempted {submission.attempts} times without finishing", now)
        return ScoreOutcome(submission_id, submission.status, "failed", submission.error)
    submission.status = SubmissionStatus.RUNNING
    submission.worker_id = worker_id
    submission.attempts += 1
    submission.started_at = now
    submission.lease_expires_at = _lease_until(settings, now)
    record_event(db, submission, RuleEventKind.CLAIMED, f"attempt {submission.attempts} by {worker_id}", now)
    db.flush()
    return None


def held_lease(db: Session, submission_id: int, worker_id: str) -> Submission | None:
    """The submission, locked, when `worker_id` still holds it (`running` under its id); else None:
    the sweeper re-queued it, another worker took it, or its owner withdrew it. A worker checks
    this in the transaction that writes its results, so results are written exactly once."""
    submission = SubmissionRepository(db).get_for_update(submission_id)
    if submission is None or submission.status != SubmissionStatus.RUNNING:
        return None
    return submission if submission.worker_id == worker_id else None


def renew_lease(db: Session, submission_id: int, worker_id: str, now: datetime, settings: Settings) -> bool:
    """Extend `worker_id`'s lease to `now + lease_s` (the scoring heartbeat); False when it no longer
    holds the submission. Not a state change: no rule event."""
    submission = held_lease(db, submission_id, worker_id)
    if submission is None:
        return False
    submission.lease_expires_at = _lease_until(settings, now)
    db.flush()
    return True


def release_lease(db: Session, submission_id: int, worker_id: str, now: datetime) -> bool:
    """After a non-transient failure: end `worker_id`'s lease now, so the next sweeper pass
    re-queues the submission (counting the attempt) instead of waiting for the lease to expire."""
    submission = held_lease(db, submission_id, worker_id)
    if submission is None:
        return False
    submission.lease_expires_at = now
    record_event(db, submission, RuleEventKind.LEASE_RELEASED, f"by {worker_id}", now)
    db.flush()
    return True


# ---- outcomes of a scoring run ---------------------------------------------------------------------


def _finish(submission: Submission, status: SubmissionStatus, error: str | None, now: datetime) -> None:
    submission.status = status
    submission.error = error
    submission.finished_at = now
    submission.lease_expires_at = None


def reject(db: Session, submission: Submission, message: str, now: datetime) -> None:
    """A file or the archive is bad (deterministic): `rejected` with the message naming file and line."""
    _finish(submission, SubmissionStatus.REJECTED, message, now)
    record_event(db, submission, RuleEventKind.REJECTED, message, now)
    db.flush()


def fail(db: Session, submission: Submission, reason: str, now: datetime) -> None:
    """A system fault that outlived its attempts: `failed` (never charged to the user's quota)."""
    _finish(submission, SubmissionStatus.FAILED, reason, now)
    record_event(db, submission, RuleEventKind.FAILED, reason, now)
    log.error("submission %s failed: %s", submission.id, reason)
    db.flush()


def mark_scored(db: Session, submission: Submission, note: str | None, now: datetime) -> None:
    """Results for the current versions are stored: `scored` (`note`: which sessions failed, if any)."""
    _finish(submission, SubmissionStatus.SCORED, note, now)
    record_event(db, submission, RuleEventKind.SCORED, note or "", now)
    db.flush()


# ---- the sweeper -----------------------------------------------------------------------------------


def requeue(db: Session, submission: Submission, now: datetime) -> None:
    """A `running` submission whose lease expired (its worker died or hangs) goes back to `queued`;
    its task is re-sent after the caller commits."""
    detail = f"lease of {submission.worker_id or 'unknown'} expired"
    _back_to_queue(submission, now)
    record_event(db, submission, RuleEventKind.REQUEUED, detail, now)
    db.flush()


def _back_to_queue(submission: Submission, now: datetime) -> None:
    """`queued` again, with no worker and its task counted as sent now (the caller sends it)."""
    submission.status = SubmissionStatus.QUEUED
    submission.worker_id = None
    submission.lease_expires_at = None
    submission.queued_at = now
    submission.last_sent_at = now


# ---- the owner and the host ------------------------------------------------------------------------


def withdraw(db: Session, submission: Submission, now: datetime) -> None:
    """`cancelled` while waiting or running (a worker finishing later finds it no longer holds the
    lease and writes nothing), `withdrawn` once finished; unpublished either way. Idempotent."""
    if submission.status in (SubmissionStatus.CANCELLED, SubmissionStatus.WITHDRAWN):
        return
    active = submission.status in ACTIVE_STATUSES
    submission.status = SubmissionStatus.CANCELLED if active else SubmissionStatus.WITHDRAWN
    submission.published = False
    submission.withdrawn_at = now
    submission.lease_expires_at = None
    kind = RuleEventKind.CANCELLED if active else RuleEventKind.WITHDRAWN
    record_event(db, submission, kind, "", now)
    db.flush()


def request_rescore(db: Session, submission: Submission, detail: str, now: datetime) -> None:
    """The host re-scores a `scored` or `failed` submission: back to `queued` with a fresh attempt
    budget. The `rescore` event marks it so that the quota keeps charging it as before."""
    _back_to_queue(submission, now)
    submission.error = None
    submission.attempts = 0
    record_event(db, submission, RuleEventKind.RESCORE, detail, now)
    db.flush()
