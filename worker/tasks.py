"""The Celery tasks: thin wrappers that open a session scope and call `app.submissions`.

`scoring.score_submission(submission_id)` re-reads the submission and acts on its state: it claims
it in a first, committed transaction (`app.submissions.scoring.claim_submission`: `running`, lease,
`attempts + 1`), then validates every file, scores and stores in a second one
(`app.submissions.scoring.score_submission`); a bad file ends as `rejected` inside that call and is
never retried. Only named transient infrastructure faults (a dropped or refused database
connection, a locked SQLite file, a broker connection error) are retried, with exponential backoff
and jitter; anything else is a bug or a deterministic failure: it is logged, the lease is ended at
once, and the sweeper re-queues the submission on its next pass and marks it `failed` with the
reason after `MAX_ATTEMPTS` claims.

`submissions.sweep()` runs the sweeper once (Celery beat schedules it; `drivebench sweeper` loops it).
"""

from __future__ import annotations

import logging
import os
import random
import socket
from datetime import UTC, datetime
from typing import Any

import kombu.exceptions
import redis.exceptions
import sqlalchemy.exc
from celery import Celery, Task
from sqlalchemy.orm import Session

from app.core.db import lock_for_write
from app.core.queue import SCORE_SUBMISSION_TASK as SCORE_TASK
from app.core.queue import SWEEP_SUBMISSIONS_TASK as SWEEP_TASK
from app.core.settings import Settings
from app.models import SubmissionStatus
from app.submissions.repository import SubmissionRepository
from app.submissions.scoring import claim_submission, score_submission
from worker.runtime import process_database
from worker.sweeper import sweep_once

logger = logging.getLogger(__name__)

#: Retry schedule for transient faults: attempt k waits uniform(0.5, 1) * min(CAP, BASE * 2**k) s.
RETRY_BASE_S = 1.0
RETRY_CAP_S = 60.0
MAX_TRANSIENT_RETRIES = 6

#: Exception types that mean "the infrastructure is briefly unavailable", never "this input is bad".
TRANSIENT_ERRORS: tuple[type[BaseException], ...] = (
    sqlalchemy.exc.OperationalError,  # connection refused/reset, server restart, SQLite "database is locked"
    sqlalchemy.exc.DisconnectionError,
    sqlalchemy.exc.TimeoutError,  # connection pool exhausted for a while
    kombu.exceptions.OperationalError,
    redis.exceptions.ConnectionError,
    redis.exceptions.TimeoutError,
    ConnectionError,  # OSError subclasses: refused / reset / aborted
)


def is_transient(exc: BaseException) -> bool:
    """True for faults worth retrying: the named transient types, or a DBAPI error that invalidated
    its connection (SQLAlchemy's disconnect detection)."""
    if isinstance(exc, TRANSIENT_ERRORS):
        return True
    return isinstance(exc, sqlalchemy.exc.DBAPIError) and bool(exc.connection_invalidated)


def retry_countdown_s(retries: int, rng: random.Random | None = None) -> float:
    """Seconds before retry number `retries` (0-based): capped exponential backoff with jitter, so a
    fleet of workers that lost the database at once does not come back in lock-step."""
    uniform = rng.uniform if rng is not None else random.uniform
    return uniform(0.5, 1.0) * min(RETRY_CAP_S, RETRY_BASE_S * 2.0**retries)


def worker_identity(hostname: str | None, task_id: str | None, retries: int = 0) -> str:
    """`<celery node>/<pid>/<task id>#<retry number>`: who holds a submission's lease (stored in its row).

    The task id and retry number end the string so that a *retry* of the same task (same id, a
    higher retry number, perhaps on another host) can take over the lease its earlier run took
    before a transient fault, instead of waiting for it to expire."""
    return f"{hostname or socket.gethostname()}/{os.getpid()}/{task_id or 'direct'}#{retries}"


def _task_and_retry(identity: str) -> tuple[str, int] | None:
    task, sep, retry = identity.rsplit("/", 1)[-1].rpartition("#")
    if not sep or not retry.isdigit():
        return None
    return task, int(retry)


def take_over_own_lease(db: Session, submission_id: int, identity: str) -> bool:
    """If the submission is `running` under an earlier run of this same task that ended in a
    transient fault (same task id, lower retry number), hand its lease to `identity`; True when it
    did. Call inside the claim transaction.

    A redelivery of the same message (same task id *and* retry number: its worker died, e.g.
    killed by the OOM killer) does not take over: the lease must expire and the sweeper count the
    attempt, or a submission that kills its worker would be redelivered forever."""
    mine = _task_and_retry(identity)
    submission = SubmissionRepository(db).get_for_update(submission_id)
    if mine is None or submission is None or submission.status != SubmissionStatus.RUNNING:
        return False
    holder = _task_and_retry(submission.worker_id or "")
    if holder is None or holder[0] != mine[0] or holder[1] >= mine[1]:
        return False
    submission.worker_id = identity
    db.flush()
    return True


def release_lease(db: Session, submission_id: int, identity: str, now: datetime) -> bool:
    """After a non-transient failure: end this worker's lease now, so the next sweeper pass
    re-queues the submission (counting the attempt) instead of waiting for the lease to expire."""
    submission = SubmissionRepository(db).get_for_update(submission_id)
    if (
        submission is None
        or submission.status != SubmissionStatus.RUNNING
        or submission.worker_id != identity
    ):
        return False
    submission.lease_expires_at = now
    db.flush()
    return True


def _release_after_failure(settings: Settings, submission_id: int, identity: str) -> None:
    try:
        with process_database.get(settings).session() as db:
            lock_for_write(db)
            release_lease(db, submission_id, identity, datetime.now(UTC))
    except Exception:
        # The database is what failed: the lease then simply expires on its own.
        logger.exception("could not release the lease of submission %s", submission_id)


def run_score_submission(settings: Settings, submission_id: int, *, worker_id: str) -> dict[str, Any]:
    """One scoring attempt: claim, committed on its own, then score and store in a second transaction.

    Committing the claim first makes the lease (and `attempts`) visible at once: if this process is
    killed mid-task, the sweeper finds the expired lease, re-queues the submission and, after
    `MAX_ATTEMPTS` claims, fails it, so a submission that kills its workers cannot loop forever.
    """
    database = process_database.get(settings)
    with database.session() as db:
        lock_for_write(db)  # SQLite: take the write lock first (no lock upgrade); no-op on PostgreSQL
        take_over_own_lease(db, submission_id, worker_id)
        not_claimed = claim_submission(db, submission_id, worker_id=worker_id, settings=settings)
    if not_claimed is not None:
        return _outcome_summary(not_claimed)
    with database.session() as db:
        outcome = score_submission(db, submission_id, worker_id=worker_id, settings=settings)
    return _outcome_summary(outcome)


def _outcome_summary(outcome: Any) -> dict[str, Any]:
    """JSON-safe summary of a ScoreOutcome for the worker log (results are in the database)."""
    summary: dict[str, Any] = {}
    for field in ("submission_id", "status", "action", "error", "sessions", "failed_sessions"):
        value = getattr(outcome, field, None)
        if value is not None:
            summary[field] = str(value) if not isinstance(value, int | float | bool) else value
    return summary or {"outcome": repr(outcome)}


def run_sweep(settings: Settings, send_task: Any) -> dict[str, Any]:
    """One sweeper pass; see `worker.sweeper.sweep_once`."""
    report = sweep_once(process_database.get(settings), settings, send_task)
    return report.to_dict()


def register_tasks(celery: Celery) -> None:
    """Define the tasks on `celery` (the app is built from settings, so tasks attach to it here)."""

    def settings_of(task: Task) -> Settings:
        settings: Settings = task.app.conf.drivebench_settings
        return settings

    @celery.task(name=SCORE_TASK, bind=True, shared=False, acks_late=True, max_retries=MAX_TRANSIENT_RETRIES)
    def score_submission_task(self: Task, submission_id: int) -> dict[str, Any]:
        worker_id = worker_identity(self.request.hostname, self.request.id, self.request.retries)
        try:
            summary = run_score_submission(settings_of(self), int(submission_id), worker_id=worker_id)
        except Exception as exc:
            if not is_transient(exc):
                # Deterministic or unknown (a bug, corrupt storage, the soft time limit): retrying
                # now would fail the same way. The lease ends now; the sweeper re-queues the
                # submission (a new attempt) and fails it with the reason after MAX_ATTEMPTS.
                logger.exception("scoring submission %s failed (not retried by this task)", submission_id)
                _release_after_failure(settings_of(self), int(submission_id), worker_id)
                raise
            countdown = retry_countdown_s(self.request.retries)
            logger.warning(
                "transient fault scoring submission %s (%s: %s); retry %d/%d in %.1f s",
                submission_id,
                type(exc).__name__,
                exc,
                self.request.retries + 1,
                MAX_TRANSIENT_RETRIES,
                countdown,
            )
            raise self.retry(exc=exc, countdown=countdown) from exc
        logger.info("submission %s: %s", submission_id, summary)
        return summary

    @celery.task(name=SWEEP_TASK, bind=True, shared=False, acks_late=True, max_retries=0)
    def sweep(self: Task) -> dict[str, Any]:
        def send(submission_id: int) -> None:
            self.app.send_task(SCORE_TASK, args=[submission_id])

        return run_sweep(settings_of(self), send)
