"""200 concurrent clients on the public read endpoints of a real API process, on SQLite and on
PostgreSQL: every one gets a 200, none waits for a pool timeout (issue: 60 concurrent requests
used to freeze the API for 30 s and end in 503s)."""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import pytest

from app.core.db import Database
from tests.e2e.stack import Stack, prepare_database, service_env
from tests.leaderboard.fabricate import fabricate_entries
from tests.service_helpers import TEST_SESSIONS

CLIENTS = 200
# Enough entries that ranking them per request (as the API once did) cannot serve 200 clients.
ENTRIES = 5000
# Generous for a loaded 2-core CI machine; the defect this guards against took 30 s and then failed.
SLOWEST_ACCEPTABLE_S = 20.0


@pytest.mark.services
@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_200_concurrent_readers_all_get_200_without_a_stall(
    backend: str, pg_url: str, redis_broker: str, tmp_path: Path
) -> None:
    database_url = f"sqlite:///{tmp_path / 'db.sqlite'}" if backend == "sqlite" else pg_url
    token = prepare_database(database_url, tmp_path / "bench")
    database = Database(database_url)
    try:
        with database.session() as db:
            fabricate_entries(db, "odometry", ENTRIES)
    finally:
        database.dispose()
    stack = Stack(service_env(database_url, redis_broker, tmp_path / "data"), tmp_path / "logs")
    stack.start_api()
    try:
        paths = [
            "/api/v1/leaderboards/odometry",
            "/api/v1/leaderboards/odometry?offset=4900",
            f"/api/v1/leaderboards/odometry/sessions/{TEST_SESSIONS[0]}",
            "/api/v1/benchmark",
            "/api/v1/status",
        ]

        def one(i: int) -> tuple[int, float]:
            headers = {"Authorization": f"Bearer {token}"} if i % 5 == 4 else {}
            path = "/api/v1/me" if headers else paths[i % len(paths)]
            started = time.monotonic()
            response = httpx.get(stack.url + path, headers=headers, timeout=60)
            return response.status_code, time.monotonic() - started

        with ThreadPoolExecutor(max_workers=CLIENTS) as pool:
            results = list(pool.map(one, range(CLIENTS)))
        statuses = sorted({status for status, _ in results})
        slowest = max(elapsed for _, elapsed in results)
        assert statuses == [200], [s for s, _ in results if s != 200][:10]
        assert slowest < SLOWEST_ACCEPTABLE_S, f"slowest request took {slowest:.1f} s"
    finally:
        stack.stop()
