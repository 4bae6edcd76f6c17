"""Submission status changes, logged and counted once they are committed, in whichever process made them.

A listener on every SQLAlchemy session notes, at flush, each `Submission` whose `status` changed (or
that was created), and after the commit logs one structured line per change and counts it
(`drivebench_submission_transitions_total`). A rolled-back change is never reported. This is how the
logs follow a submission (`submission.uploaded` in the API, `submission.running` — the claim — and
`submission.scored` in the worker, `submission.queued` again when the sweeper re-queues it) without
a log call beside each status assignment.

When a change to `scored` commits, the time since the upload is observed
(`drivebench_upload_to_score_seconds{track}`).
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from celery.signals import before_task_publish
from sqlalchemy import event as sa_event
from sqlalchemy import inspect
from sqlalchemy.orm import Session

from app.core.logs import bind, configure_logging, current_context, event
from app.core.observability import SUBMISSION_TRANSITIONS, SWEEPER_ACTIONS, UPLOAD_TO_SCORE
from app.core.queue import SCORE_SUBMISSION_TASK
from app.core.settings import Settings
from app.models import Submission, SubmissionStatus, Track

log = logging.getLogger("app.submissions.events")

_PENDING_KEY = "drivebench_status_changes"
_install_lock = threading.Lock()
_installed = False
_track_names: dict[int, str] = {}


@dataclass(frozen=True)
class StatusChange:
    submission_id: int
    from_status: str | None
    to_status: str
    track: str
    created_at: datetime | None
    attempts: int
    worker_id: str | None
    error: str | None


def _track_name(session: Session, track_id: int) -> str:
    name = _track_names.get(track_id)
    if name is None:
        track = session.get(Track, track_id)  # in the identity map almost always; inside the flush
        name = track.name if track is not None else str(track_id)
        _track_names[track_id] = name
    return name


def _after_flush(session: Session, _flush_context: Any) -> None:
    changes: list[StatusChange] = session.info.setdefault(_PENDING_KEY, [])
    for obj in list(session.new) + list(session.dirty):
        if not isinstance(obj, Submission):
            continue
        history = inspect(obj).attrs.status.history
        if obj in session.new:
            before: str | None = None
        elif history.has_changes():
            before = str(history.deleted[0]) if history.deleted else None
        else:
            continue
        if before == obj.status:
            continue
        changes.append(
            StatusChange(
                submission_id=int(obj.id),
                from_status=before,
                to_status=str(obj.status),
                track=_track_name(session, obj.track_id),
                created_at=obj.created_at,
                attempts=int(obj.attempts or 0),
                worker_id=obj.worker_id,
                error=obj.error,
            )
        )


def _after_commit(session: Session) -> None:
    changes: list[StatusChange] = session.info.pop(_PENDING_KEY, [])
    now = datetime.now(UTC)
    for change in changes:
        report(change, now)


def _after_rollback(session: Session) -> None:
    session.info.pop(_PENDING_KEY, None)


def report(change: StatusChange, now: datetime) -> None:
    SUBMISSION_TRANSITIONS.labels(from_status=change.from_status or "new", to_status=change.to_status).inc()
    if (change.from_status, change.to_status) == (
        SubmissionStatus.RUNNING.value,
        SubmissionStatus.QUEUED.value,
    ):
        SWEEPER_ACTIONS.labels(action="requeued").inc()  # only the sweeper puts a running one back
    fields: dict[str, Any] = {
        "submission_id": change.submission_id,
        "from_status": change.from_status,
        "status": change.to_status,
        "track": change.track,
        "attempts": change.attempts,
    }
    name = "submission.uploaded" if change.from_status is None else f"submission.{change.to_status}"
    words = f"submission {change.submission_id}: {change.from_status or 'new'} -> {change.to_status}"
    if change.to_status == SubmissionStatus.RUNNING.value:
        fields["worker_id"] = change.worker_id
        words += f" (claimed by {change.worker_id}, attempt {change.attempts})"
    if change.error and change.to_status != SubmissionStatus.SCORED.value:
        fields["error"] = change.error[:500]
    if change.to_status == SubmissionStatus.SCORED.value and change.created_at is not None:
        waited_s = max(0.0, (now - change.created_at).total_seconds())
        UPLOAD_TO_SCORE.labels(track=change.track).observe(waited_s)
        fields["upload_to_score_s"] = round(waited_s, 3)
    if change.from_status is None:
        bind(submission_id=change.submission_id)  # the upload request's own line carries the new id
    event(log, name, words, **fields)


#: Message header carrying the request id of the request that caused a task (read by the worker).
REQUEST_ID_HEADER = "drivebench_request_id"


def _before_task_publish(
    sender: str | None = None, body: Any = None, headers: dict[str, Any] | None = None, **_kwargs: Any
) -> None:
    """Every task sent from this process: the request id rides along, and the send is logged."""
    context = current_context()
    if headers is not None and context.get("request_id") and REQUEST_ID_HEADER not in headers:
        headers[REQUEST_ID_HEADER] = context["request_id"]
    args = body[0] if isinstance(body, list | tuple) and body else []
    submission_id = args[0] if sender == SCORE_SUBMISSION_TASK and args else None
    event(log, "task.sent", f"{sender} sent", task=sender, submission_id=submission_id)


def install() -> None:
    """Listen on every Session and every task publish (idempotent; the API, the worker and the sweeper
    call it at start)."""
    global _installed
    with _install_lock:
        if _installed:
            return
        sa_event.listen(Session, "after_flush", _after_flush)
        sa_event.listen(Session, "after_commit", _after_commit)
        sa_event.listen(Session, "after_rollback", _after_rollback)
        before_task_publish.connect(_before_task_publish, weak=False)
        _installed = True


def setup_process_logs(settings: Settings, process: str) -> None:
    """For a process other than the API and the worker (the sweeper loop): the log format and the
    status-change listeners, in one call."""
    configure_logging(settings, process)
    install()
