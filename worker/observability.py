"""The worker's side of observability: heartbeats, task logs and metrics, connected to Celery's signals.

- Logging: Celery's own logging setup is replaced (`setup_logging`) by `app.core.logs` so worker lines
  have the API's format (JSON in production) and carry `task_id`, `submission_id` and the
  `request_id` of the upload that sent the task (it travels in the message headers, added by
  `app.operations.events` where the task is published).
- Heartbeats: when the worker is ready, its main process writes its row at once (so health counts it
  from the moment it logs "ready") and then every `HEARTBEAT_INTERVAL_S` from a daemon thread; a clean
  shutdown deletes the row. Pool processes never write heartbeats (a forked child drops the engine).
- Metrics: task starts/successes/retries/failures, scoring duration per track and outcome. With
  `WORKER_METRICS_PORT` set, the main process serves the metrics of all its pool processes (the
  multi-process folder) on that port, for hosts that run workers away from the API.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from datetime import UTC, datetime
from typing import Any

from celery.signals import (
    setup_logging,
    task_failure,
    task_postrun,
    task_prerun,
    task_retry,
    worker_init,
    worker_ready,
    worker_shutdown,
)
from sqlalchemy import Engine, select
from sqlalchemy.orm import Session, sessionmaker

from app.core import logs
from app.core.db import create_db_engine, create_session_factory, lock_for_write, session_scope
from app.core.observability import SCORING_DURATION, TASKS, WORKER_HEARTBEATS, multiprocess_dir
from app.core.queue import SCORE_SUBMISSION_TASK
from app.core.settings import Settings, get_settings
from app.models import Submission, Track
from app.operations import events as submission_events
from app.operations import service as operations
from worker.runtime import process_database

logger = logging.getLogger("worker.tasks")
REQUEST_ID_HEADER = "drivebench_request_id"


class Heartbeat:
    """Writes this worker node's heartbeat row now and then every `interval_s`, until `stop()`."""

    def __init__(self, settings: Settings, hostname: str) -> None:
        self.settings = settings
        self.hostname = hostname
        self.pid = os.getpid()
        self.interval_s = settings.heartbeat_interval_s
        self._stop = threading.Event()
        self._engine: Engine | None = None
        self._factory: sessionmaker[Session] | None = None
        self._thread: threading.Thread | None = None
        # A pool process forked after this point must not use (or close) the parent's connections.
        os.register_at_fork(after_in_child=self._drop_in_child)

    def _drop_in_child(self) -> None:
        if self._engine is not None:
            self._engine.dispose(close=False)
        self._engine = None
        self._factory = None

    def _session_factory(self) -> sessionmaker[Session]:
        if self._factory is None:
            self._engine = create_db_engine(self.settings.database_url, pool_size=1)
            self._factory = create_session_factory(self._engine)
        return self._factory

    def beat_once(self) -> bool:
        """One beat; False (logged, not raised) when the database is unreachable: the next one retries."""
        try:
            with session_scope(self._session_factory()) as db:
                lock_for_write(db)
                row = operations.beat(db, self.hostname, self.pid, datetime.now(UTC), self.settings)
                beats = row.beats
        except Exception as exc:
            logger.warning("heartbeat of %s not written: %s: %s", self.hostname, type(exc).__name__, exc)
            return False
        WORKER_HEARTBEATS.labels(worker=self.hostname).inc()
        if beats == 1:
            logs.event(
                logger, "worker.heartbeat", f"{self.hostname} alive (pid {self.pid})", worker=self.hostname
            )
        return True

    def start(self) -> None:
        self.beat_once()
        self._thread = threading.Thread(target=self._loop, name="drivebench-heartbeat", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.wait(self.interval_s):
            self.beat_once()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        try:
            with session_scope(self._session_factory()) as db:
                lock_for_write(db)
                operations.forget_worker(db, self.hostname, self.pid)
        except Exception as exc:
            logger.warning("heartbeat row of %s not removed: %s", self.hostname, exc)
        if self._engine is not None:
            self._engine.dispose()


_heartbeat: Heartbeat | None = None
_running: dict[str, tuple[float, Any]] = {}


def _settings(sender: Any) -> Settings:
    app = getattr(sender, "app", None)
    settings = getattr(getattr(app, "conf", None), "drivebench_settings", None)
    return settings if isinstance(settings, Settings) else get_settings()


@setup_logging.connect
def _configure_logging(**_kwargs: Any) -> None:
    # Connected, so Celery leaves the root logger to us.
    logs.configure_logging(get_settings(), "worker")


@worker_init.connect
def _install(**_kwargs: Any) -> None:
    submission_events.install()  # before the pool forks: every pool process inherits the listeners


@worker_ready.connect
def _start_heartbeat(sender: Any = None, **_kwargs: Any) -> None:
    global _heartbeat
    settings = _settings(sender)
    hostname = str(getattr(sender, "hostname", None) or f"celery@{socket.gethostname()}")
    _heartbeat = Heartbeat(settings, hostname)
    _heartbeat.start()
    if settings.worker_metrics_port:
        _serve_metrics(settings.worker_metrics_port)


@worker_shutdown.connect
def _stop_heartbeat(**_kwargs: Any) -> None:
    global _heartbeat
    if _heartbeat is not None:
        _heartbeat.stop()
        _heartbeat = None


def _serve_metrics(port: int) -> None:
    from prometheus_client import REGISTRY, CollectorRegistry, start_http_server
    from prometheus_client.multiprocess import MultiProcessCollector

    folder = multiprocess_dir()
    registry = REGISTRY
    if folder is not None:
        registry = CollectorRegistry()
        MultiProcessCollector(registry, path=folder)
    start_http_server(port, registry=registry)
    logs.event(logger, "worker.metrics", f"metrics on port {port}", port=port)


def _submission_id(task: Any, args: Any) -> int | None:
    if getattr(task, "name", None) != SCORE_SUBMISSION_TASK or not args:
        return None
    try:
        return int(args[0])
    except (TypeError, ValueError):
        return None


@task_prerun.connect
def _task_started(task_id: str = "", task: Any = None, args: Any = None, **_kwargs: Any) -> None:
    submission_id = _submission_id(task, args)
    request_id = getattr(getattr(task, "request", None), REQUEST_ID_HEADER, None)
    context = logs.log_context(request_id=request_id, task_id=task_id, submission_id=submission_id)
    context.__enter__()
    _running[task_id] = (time.perf_counter(), context)
    name = getattr(task, "name", "?")
    TASKS.labels(task=name, state="started").inc()
    retries = getattr(getattr(task, "request", None), "retries", 0)
    logs.event(logger, "task.started", f"{name} started (retry {retries})", task=name, retries=retries)


def _track_of(settings: Settings, submission_id: int) -> str:
    try:
        with process_database.get(settings).session() as db:
            query = select(Track.name).join(Submission, Submission.track_id == Track.id)
            name = db.scalar(query.where(Submission.id == submission_id))
    except Exception:
        return "unknown"
    return str(name) if name else "unknown"


@task_postrun.connect
def _task_finished(
    task_id: str = "", task: Any = None, args: Any = None, retval: Any = None, state: str = "", **_kwargs: Any
) -> None:
    started, context = _running.pop(task_id, (None, None))
    name = getattr(task, "name", "?")
    try:
        elapsed_s = time.perf_counter() - started if started is not None else 0.0
        submission_id = _submission_id(task, args)
        outcome = state or "unknown"
        if isinstance(retval, dict):
            outcome = str(retval.get("status") or retval.get("action") or outcome)
        if state == "SUCCESS":
            TASKS.labels(task=name, state="succeeded").inc()
        if submission_id is not None and state == "SUCCESS":
            SCORING_DURATION.labels(track=_track_of(_settings(task), submission_id), outcome=outcome).observe(
                elapsed_s
            )
        logs.event(
            logger,
            "task.finished",
            f"{name} {state.lower() or 'finished'} in {elapsed_s:.2f} s: {outcome}",
            task=name,
            state=state,
            outcome=outcome,
            duration_s=round(elapsed_s, 3),
            result=retval if isinstance(retval, dict) else None,
        )
    finally:
        if context is not None:
            context.__exit__(None, None, None)


@task_retry.connect
def _task_retried(sender: Any = None, reason: Any = None, **_kwargs: Any) -> None:
    name = getattr(sender, "name", "?")
    TASKS.labels(task=name, state="retried").inc()
    logs.event(logger, "task.retry", f"{name} will be retried: {reason}", logging.WARNING, task=name)


@task_failure.connect
def _task_failed(sender: Any = None, exception: BaseException | None = None, **_kwargs: Any) -> None:
    name = getattr(sender, "name", "?")
    TASKS.labels(task=name, state="failed").inc()
    logs.event(
        logger,
        "task.failed",
        f"{name} failed: {type(exception).__name__ if exception else '?'}: {exception}",
        logging.ERROR,
        task=name,
    )
