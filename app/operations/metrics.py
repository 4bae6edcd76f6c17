"""State metrics read from the database when Prometheus scrapes the API (`GET /-/metrics`).

Counters and histograms live in the processes that count (`app.core.observability`); what the
database knows (how many submissions are in each status, how deep the queue is, which workers beat
lately) is read here, in one short read-only session per scrape, so every API process reports the
same, true numbers however many processes there are.
"""

from __future__ import annotations

from datetime import UTC, datetime

from prometheus_client import CollectorRegistry, Gauge

from app.core.db import Database
from app.core.settings import Settings
from app.operations.repository import HeartbeatRepository, SubmissionCountRepository
from app.operations.service import alive_since


def state_registry(database: Database, settings: Settings, now: datetime | None = None) -> CollectorRegistry:
    """A fresh registry holding the database's state as gauges (empty gauges if the database is down:
    `drivebench_database_up` says which)."""
    now = now or datetime.now(UTC)
    registry = CollectorRegistry()
    up = Gauge("drivebench_database_up", "1 when the scrape could read the database", registry=registry)
    submissions = Gauge(
        "drivebench_submissions", "Submissions by track and status", ["track", "status"], registry=registry
    )
    queue_depth = Gauge(
        "drivebench_queue_depth", "Submissions queued for scoring (not yet claimed)", registry=registry
    )
    oldest = Gauge(
        "drivebench_queue_oldest_age_seconds",
        "How long the oldest queued submission has waited (0 when none)",
        registry=registry,
    )
    alive = Gauge("drivebench_workers_alive", "Workers whose heartbeat is recent", registry=registry)
    age = Gauge(
        "drivebench_worker_heartbeat_age_seconds",
        "Seconds since each known worker's last heartbeat",
        ["worker"],
        registry=registry,
    )
    try:
        with database.session() as db:
            counts = SubmissionCountRepository(db).by_track_and_status()
            oldest_queued_at = SubmissionCountRepository(db).oldest_queued_at()
            beats = [(row.hostname, row.seen_at) for row in HeartbeatRepository(db).all()]
    except Exception:
        up.set(0)
        return registry
    up.set(1)
    queued = 0
    for track, status, n in counts:
        submissions.labels(track=track, status=status).set(n)
        if status == "queued":
            queued += n
    queue_depth.set(queued)
    oldest.set(max(0.0, (now - oldest_queued_at).total_seconds()) if oldest_queued_at else 0.0)
    since = alive_since(now, settings)
    alive.set(sum(1 for _name, seen_at in beats if seen_at >= since))
    for name, seen_at in beats:
        age.labels(worker=name).set(max(0.0, (now - seen_at).total_seconds()))
    return registry
