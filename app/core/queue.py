"""The Celery *client* the app uses to send work; it never imports `worker/` (tasks are sent by name).

Tasks are buffered during a request or unit of work (`TaskBuffer`) and published only after the
transaction that created their rows has committed (`TaskBuffer.flush`); on rollback they are dropped
(`TaskBuffer.discard`). A message lost between commit and publish is re-sent by the sweeper, which
finds `queued` submissions whose `last_sent_at` is too old.

Messages go to Celery's default queue ("celery") with the JSON serializer; the worker app must use
the same broker URL. Task: "scoring.score_submission", args [submission_id: int].

The task names are defined here, once: the API sends by name (it never imports `worker/`) and
`worker.tasks` registers its tasks under these names.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from typing import Any

from celery import Celery

from app.core.broker import filesystem_transport_options

#: Scores one submission; args [submission_id]. Sent by the API, re-sent by the sweeper.
SCORE_SUBMISSION_TASK = "scoring.score_submission"
#: One sweeper pass (`worker.sweeper.sweep_once`); no args. Scheduled by Celery beat.
SWEEP_SUBMISSIONS_TASK = "submissions.sweep"

log = logging.getLogger(__name__)


class TaskQueue:
    """A lazily created Celery client for `broker_url` (no connection is opened at construction)."""

    def __init__(self, broker_url: str) -> None:
        self.broker_url = broker_url
        self._celery: Celery | None = None
        self._lock = threading.Lock()

    @property
    def celery(self) -> Celery:
        with self._lock:
            if self._celery is None:
                app = Celery("drivebench-client", broker=self.broker_url, set_as_current=False)
                app.conf.update(
                    task_serializer="json",
                    accept_content=["json"],
                    task_send_sent_event=True,  # Flower sees a task from the moment it is sent
                    task_publish_retry=True,
                    task_publish_retry_policy={"max_retries": 3, "interval_start": 0.2, "interval_step": 0.5},
                    broker_connection_retry_on_startup=True,
                    broker_connection_timeout=5,
                )
                # Embedded default: kombu's filesystem transport needs its folders (shared with the
                # workers, see app.core.broker); None for Redis and other brokers.
                transport_options = filesystem_transport_options(self.broker_url)
                if transport_options is not None:
                    app.conf.broker_transport_options = transport_options
                self._celery = app
            return self._celery

    def send(self, name: str, args: list[Any]) -> None:
        self.celery.send_task(name, args=args)

    def ping_broker(self) -> None:
        """Raises if the broker cannot be reached within a couple of seconds."""
        with self.celery.connection_for_write() as conn:
            conn.ensure_connection(max_retries=1, timeout=2)

    def close(self) -> None:
        with self._lock:
            if self._celery is not None:
                self._celery.close()
            self._celery = None


@dataclass
class TaskBuffer:
    """Tasks to send once the current transaction commits."""

    pending: list[tuple[str, list[Any]]] = field(default_factory=list)

    def add(self, name: str, args: list[Any]) -> None:
        self.pending.append((name, list(args)))

    def score_submission(self, submission_id: int) -> None:
        self.add(SCORE_SUBMISSION_TASK, [submission_id])

    def flush(self, queue: TaskQueue) -> int:
        """Publish every pending task (call after commit). A failed publish is logged, not raised: the row
        is committed as `queued` and the sweeper re-sends it. Returns the number published."""
        sent = 0
        pending, self.pending = self.pending, []
        for name, args in pending:
            try:
                queue.send(name, args)
                sent += 1
            except Exception:
                log.exception("could not publish %s%r; the sweeper will re-send it", name, args)
        return sent

    def discard(self) -> None:
        self.pending.clear()
