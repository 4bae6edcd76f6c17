"""Outages longer than the retries (issue 9 §4). A database that stays away after the worker's
transient-retry budget is spent: the claim never committed, so the submissions are still `queued`,
and the sweeper re-sends them once it reaches the database again. A Redis that stays away longer
than Celery's reconnect budget would allow, and comes back empty: the worker keeps trying (no
budget, `BROKER_CONNECTION_MAX_RETRIES` unset), the API keeps accepting uploads, and the sweeper
re-sends the lost messages. Afterwards every accepted submission is scored, exactly once, with no
manual step."""

from __future__ import annotations

import time
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest

from tests.e2e.procs import (
    FlakyTcpProxy,
    Proc,
    ThrowawayRedis,
    drivebench,
    wait_for,
    worker_argv,
    worker_ready,
)
from tests.e2e.stack import (
    Stack,
    create_submission,
    service_env,
    settings_for,
    submission_row,
    submit,
    wait_status,
    wait_terminal,
)
from tests.service_helpers import TEST_SESSIONS, trajectory_archive
from tests.worker.conftest import PreparedService
from tests.worker.test_tasks import _results
from worker.tasks import MAX_TRANSIENT_RETRIES


@pytest.mark.services
@pytest.mark.timeout(600)
def test_a_database_outage_longer_than_the_retry_budget_ends_with_every_submission_scored_once(
    prepared: PreparedService, redis_broker: str, tmp_path: Path
) -> None:
    upstream = urlsplit(prepared.database_url)
    proxy = FlakyTcpProxy((upstream.hostname or "127.0.0.1", upstream.port or 5432))
    proxied_url = upstream._replace(netloc=f"{upstream.username}@127.0.0.1:{proxy.port}").geturl()
    # Worker and sweeper both reach the database through the proxy: the outage cuts them both off.
    env = service_env(proxied_url, redis_broker, tmp_path / "data", QUEUED_RESEND_S="5")
    logs = tmp_path / "logs"
    worker = Proc("outage", worker_argv("outage@test"), env, logs)
    sweeper = Proc("sweeper", drivebench("sweeper", "--interval", "2"), env, logs)
    try:
        wait_for(lambda: worker_ready(worker), timeout_s=60, what="worker ready")
        proxy.down()
        settings = settings_for(prepared.database_url, redis_broker, prepared.root)
        ids = [
            create_submission(settings, trajectory_archive(scale=1.002 + i / 1000), method=f"outage-{i}")
            for i in range(2)
        ]
        # Every retry of the first message is spent while the database is still away.
        wait_for(
            lambda: (
                "raised unexpected" in worker.log()
                and f"retry {MAX_TRANSIENT_RETRIES}/{MAX_TRANSIENT_RETRIES}" in worker.log()
            ),
            timeout_s=240,
            what="the worker to give up on its retries",
            poll_s=1.0,
        )
        for submission_id in ids:
            row = submission_row(prepared.database_url, submission_id)
            assert (row.status, row.attempts) == ("queued", 0), "nothing was claimed during the outage"
        proxy.up()
        for submission_id in ids:
            row = wait_status(
                prepared.database_url, submission_id, {"scored", "rejected", "failed"}, timeout_s=120
            )
            assert (row.status, row.attempts) == ("scored", 1), row.error
            assert _results(prepared.database_url, submission_id) == (1, len(TEST_SESSIONS))
        assert sweeper.popen.poll() is None, "the sweeper survived the outage"
        assert proxy.refused >= 1
    finally:
        for proc in (sweeper, worker):
            proc.stop()
        proxy.close()


# Reconnect tries the worker must survive: more than a budget of this many would allow, and long
# enough (2 + 4 + 6 + 8 + 10 s between tries) that Redis is away for about half a minute.
OUTAGE_TRIES = 5


@pytest.mark.services
@pytest.mark.timeout(600)
def test_a_redis_outage_longer_than_the_reconnect_budget_ends_with_every_submission_scored_once(
    prepared: PreparedService, tmp_path: Path
) -> None:
    redis_server = ThrowawayRedis(tmp_path / "redis")
    env = service_env(prepared.database_url, redis_server.url, tmp_path / "data", QUEUED_RESEND_S="5")
    stack = Stack(env, tmp_path / "logs")
    sweeper = Proc("sweeper", drivebench("sweeper", "--interval", "2"), env, tmp_path / "logs")
    try:
        stack.start_api()
        worker = stack.start_worker("redis-outage@test")
        # Beside it, a worker with a reconnect budget, as Celery has by default (100 tries, ~48 min):
        # what the default worker would do in an outage longer than that.
        budgeted = stack.start_worker("budgeted@test", {**env, "BROKER_CONNECTION_MAX_RETRIES": "2"})
        queued_before = submit(
            stack.url, prepared.token, trajectory_archive(scale=1.010), track="odometry", method="before"
        )["id"]
        # Let the first one be scored, then take Redis away with whatever it held.
        wait_terminal(stack.url, prepared.token, [queued_before], timeout_s=120)
        redis_server.stop()
        ids = []
        for i in range(2):
            started = time.monotonic()
            body = submit(
                stack.url,
                prepared.token,
                trajectory_archive(scale=1.020 + i / 1000),
                track="odometry",
                method=f"redis-outage-{i}",
            )
            assert body["status"] == "queued"
            assert time.monotonic() - started < 30, "an upload waits a bounded time for the broker"
            ids.append(body["id"])
        health = httpx.get(f"{stack.url}/api/v1/health", timeout=30)
        assert health.json()["broker"].startswith("error"), health.text  # said, not hung
        wait_for(
            lambda: worker.log().count("consumer: Cannot connect to redis") >= OUTAGE_TRIES,
            timeout_s=240,
            what=f"the worker to fail {OUTAGE_TRIES} reconnect tries",
            poll_s=1.0,
        )
        assert worker.popen.poll() is None, f"the worker gave up:\n{worker.log()[-3000:]}"
        assert f"({OUTAGE_TRIES}/None)" in worker.log(), "tries without a budget"
        wait_for(lambda: budgeted.popen.poll() is not None, timeout_s=30, what="the budgeted worker to exit")
        assert "Unrecoverable error: OperationalError" in budgeted.log()
        assert sweeper.popen.poll() is None, f"the sweeper died:\n{sweeper.log()[-3000:]}"
        for submission_id in ids:
            assert submission_row(prepared.database_url, submission_id).status == "queued"

        back = time.monotonic()
        redis_server.start()  # empty: the outage lost every message
        final = wait_terminal(stack.url, prepared.token, ids, timeout_s=180)
        recovery_s = time.monotonic() - back
        for submission_id in ids:
            row = submission_row(prepared.database_url, submission_id)
            assert (final[submission_id]["status"], row.attempts) == ("scored", 1), row.error
            assert _results(prepared.database_url, submission_id) == (1, len(TEST_SESSIONS))
        assert worker.popen.poll() is None and sweeper.popen.poll() is None
        print(f"redis outage: every submission scored {recovery_s:.1f} s after Redis came back")
    finally:
        sweeper.stop()
        stack.stop()
        redis_server.stop()
