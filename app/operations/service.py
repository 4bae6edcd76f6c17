"""Health (liveness, readiness, the §9 summary) and worker heartbeats.

Health answers in milliseconds: the database check is one `SELECT 1` and one indexed count, the
broker check opens (or reuses) one connection with a short timeout and is cached for a moment, and
the number of live workers comes from the rows the workers write themselves (`beat`), never from a
broadcast ping made inside the request (which waited the whole ping timeout, 1.2 s, on every call).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy.orm import Session

from app.core.db import Database, ping
from app.core.queue import TaskQueue
from app.core.settings import Settings
from app.models import WorkerHeartbeat
from app.operations.repository import HeartbeatRepository

#: A worker is alive while its last beat is younger than this many beat intervals.
ALIVE_BEATS = 3.0
#: Rows older than this many beat intervals are deleted by the beats of other workers.
PRUNE_BEATS = 30.0
#: How long one broker check is trusted, seconds: a health poll every few ms costs one check.
BROKER_CHECK_TTL_S = 1.0


def alive_since(now: datetime, settings: Settings) -> datetime:
    return now - timedelta(seconds=ALIVE_BEATS * settings.heartbeat_interval_s)


def beat(db: Session, hostname: str, pid: int, now: datetime, settings: Settings) -> WorkerHeartbeat:
    """Record that worker `hostname` (process `pid`) is alive at `now`; prune long-dead rows."""
    repo = HeartbeatRepository(db)
    row = repo.beat(hostname, pid, now)
    repo.prune(now - timedelta(seconds=PRUNE_BEATS * settings.heartbeat_interval_s))
    return row


def forget_worker(db: Session, hostname: str, pid: int) -> None:
    """A clean worker shutdown: its row goes at once (health stops counting it now)."""
    HeartbeatRepository(db).remove(hostname, pid)


def count_alive_workers(db: Session, now: datetime, settings: Settings) -> int:
    return HeartbeatRepository(db).count_alive(alive_since(now, settings))


@dataclass(frozen=True)
class Check:
    ok: bool
    detail: str = "ok"


class BrokerCheck:
    """`TaskQueue.ping_broker()` with its answer cached for `ttl_s` (one per process, thread-safe)."""

    def __init__(self, queue: TaskQueue, ttl_s: float = BROKER_CHECK_TTL_S) -> None:
        self.queue = queue
        self.ttl_s = ttl_s
        self._lock = threading.Lock()
        self._checked_at = -float("inf")
        self._result = Check(False, "not checked")

    def __call__(self) -> Check:
        with self._lock:
            if time.monotonic() - self._checked_at < self.ttl_s:
                return self._result
            try:
                self.queue.ping_broker()
                self._result = Check(True)
            except Exception as exc:
                self._result = Check(False, f"error: {type(exc).__name__}")
            self._checked_at = time.monotonic()
            return self._result


@dataclass(frozen=True)
class Readiness:
    database: Check
    broker: Check
    workers: int

    @property
    def ready(self) -> bool:
        return self.database.ok and self.broker.ok

    def to_dict(self) -> dict[str, Any]:
        return {"database": self.database.detail, "broker": self.broker.detail, "workers": self.workers}


def readiness(database: Database, broker: BrokerCheck, now: datetime, settings: Settings) -> Readiness:
    """Database reachable (and the live workers it knows of), broker reachable."""
    workers = 0
    try:
        with database.session() as db:
            ping(db)
            workers = count_alive_workers(db, now, settings)
        database_check = Check(True)
    except Exception as exc:
        database_check = Check(False, f"error: {type(exc).__name__}")
    return Readiness(database=database_check, broker=broker(), workers=workers)
