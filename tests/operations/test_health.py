"""Health: liveness without I/O, readiness on database and broker, workers counted from heartbeat rows."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import select

from app.core.db import Database
from app.core.settings import Settings
from app.models import WorkerHeartbeat
from app.operations import service


def _beat(database: Database, hostname: str, at: datetime, pid: int = 1234) -> None:
    with database.session() as db:
        service.beat(db, hostname, pid, at, Settings(heartbeat_interval_s=10.0))


def test_liveness_answers_alive_without_touching_database_or_broker(api_settings: Settings) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app

    broken = api_settings.model_copy(
        update={
            "database_url": "postgresql://postgres@127.0.0.1:1/none",
            "broker_url": "redis://127.0.0.1:1/0",
        }
    )
    with TestClient(create_app(broken)) as client:
        response = client.get("/api/v1/health/live")
        assert (response.status_code, response.json()) == (200, {"status": "alive"})
        assert response.headers["cache-control"] == "no-store"
        ready = client.get("/api/v1/health/ready")
        assert ready.status_code == 503
        body = ready.json()
        assert body["status"] == "not ready"
        assert body["database"].startswith("error: ") and body["broker"].startswith("error: ")


def test_readiness_is_ok_with_database_and_broker_up(client: Any) -> None:
    response = client.get("/api/v1/health/ready")
    assert response.status_code == 200
    assert response.json() == {"status": "ready", "database": "ok", "broker": "ok", "workers": 0}


def test_health_counts_workers_from_recent_heartbeat_rows_not_by_pinging(
    client: Any, database: Database
) -> None:
    # No worker process exists at all: only rows. A ping-based count would say 0.
    now = datetime.now(UTC)
    _beat(database, "w1@host", now)
    _beat(database, "w2@host", now - timedelta(seconds=5))
    _beat(database, "gone@host", now - timedelta(seconds=31))  # older than 3 intervals of 10 s
    body = client.get("/api/v1/health").json()
    assert body == {"database": "ok", "broker": "ok", "workers": 2}
    assert client.get("/api/v1/health/ready").json()["workers"] == 2


def test_a_beat_refreshes_the_row_a_restart_replaces_it_and_long_dead_rows_are_pruned(
    database: Database,
) -> None:
    t0 = datetime(2026, 12, 16, 12, 0, tzinfo=UTC)
    _beat(database, "w1@host", t0, pid=10)
    _beat(database, "w1@host", t0 + timedelta(seconds=10), pid=10)
    _beat(database, "old@host", t0 - timedelta(hours=1), pid=7)
    with database.session() as db:
        rows = {
            r.hostname: (r.pid, r.beats, r.started_at, r.seen_at) for r in db.scalars(select(WorkerHeartbeat))
        }
    assert rows["w1@host"] == (10, 2, t0, t0 + timedelta(seconds=10))
    _beat(database, "w1@host", t0 + timedelta(seconds=20), pid=11)  # the node restarted: a new process
    with database.session() as db:
        rows = {r.hostname: (r.pid, r.beats, r.started_at) for r in db.scalars(select(WorkerHeartbeat))}
    # 30 intervals (300 s) without a beat: pruned by the others' beats.
    assert rows == {"w1@host": (11, 1, t0 + timedelta(seconds=20))}


def test_forget_worker_removes_only_that_process_row(database: Database) -> None:
    now = datetime.now(UTC)
    _beat(database, "w1@host", now, pid=10)
    with database.session() as db:
        service.forget_worker(db, "w1@host", pid=99)  # another process of that name: not ours
        assert service.count_alive_workers(db, now, Settings()) == 1
        service.forget_worker(db, "w1@host", pid=10)
        assert service.count_alive_workers(db, now, Settings()) == 0


def test_the_broker_check_is_cached_for_its_ttl() -> None:
    calls: list[int] = []

    class CountingQueue:
        def ping_broker(self) -> None:
            calls.append(1)
            if len(calls) > 1:
                raise ConnectionError("down")

    check = service.BrokerCheck(CountingQueue(), ttl_s=60.0)  # type: ignore[arg-type]
    assert check() == service.Check(True) and check() == service.Check(True)
    assert calls == [1]
    check.ttl_s = 0.0
    assert check() == service.Check(False, "error: ConnectionError")
