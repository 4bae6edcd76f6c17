"""Outages longer than the retries (issue 9 §4): a database that stays away after the worker's
transient-retry budget is spent. Afterwards every accepted submission is scored, exactly once, with
no manual step: the claim never committed, so the submissions are still `queued`, and the sweeper
re-sends them once it reaches the database again."""

from __future__ import annotations

from pathlib import Path
from urllib.parse import urlsplit

import pytest

from tests.e2e.procs import FlakyTcpProxy, Proc, drivebench, wait_for, worker_argv, worker_ready
from tests.e2e.stack import create_submission, service_env, settings_for, submission_row, wait_status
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
