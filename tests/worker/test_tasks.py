"""The scoring task in a real Celery worker process (PostgreSQL + Redis, no eager mode).

- a bad file is a deterministic failure: `rejected` with the file and line, one attempt, no retry;
- a database that drops every connection for a while is a transient fault: the task retries with
  backoff and scores the submission once the database is back, without burning attempts;
- a retry of the same task takes over its own lease; a redelivery of the same message does not.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from sqlalchemy import func, select

from app.benchmarks.naming import session_to_filename
from app.core.db import Database
from app.models import AggregateResult, SessionResult, Submission, SubmissionStatus
from app.submissions.lifecycle import take_over_lease
from tests.e2e.procs import FlakyTcpProxy, Proc, wait_for, worker_argv, worker_ready
from tests.e2e.stack import create_submission, service_env, settings_for, submission_row, wait_status
from tests.service_helpers import ALL_SESSIONS, TEST_SESSIONS, estimate_text, trajectory_archive, zip_archive
from tests.worker.conftest import PreparedService
from worker.tasks import worker_identity

pytestmark = [pytest.mark.services, pytest.mark.timeout(180)]

NOW = datetime(2026, 12, 1, tzinfo=UTC)


def _start_worker(env: dict[str, str], log_dir: Path, node: str) -> Proc:
    proc = Proc(node.split("@")[0], worker_argv(node), env, log_dir)
    wait_for(lambda: worker_ready(proc), timeout_s=60, what=f"worker {node} ready")
    return proc


@pytest.fixture(scope="module")
def worker(prepared: PreparedService) -> Iterator[Proc]:
    env = service_env(prepared.database_url, prepared.broker_url, prepared.root / "data")
    proc = _start_worker(env, prepared.root / "logs", "tasks@test")
    yield proc
    proc.stop()


def _results(database_url: str, submission_id: int) -> tuple[int, int]:
    database = Database(database_url)
    try:
        with database.session() as db:
            aggregates = db.scalar(
                select(func.count())
                .select_from(AggregateResult)
                .where(AggregateResult.submission_id == submission_id)
            )
            sessions = db.scalar(
                select(func.count())
                .select_from(SessionResult)
                .where(SessionResult.submission_id == submission_id)
            )
    finally:
        database.dispose()
    return int(aggregates or 0), int(sessions or 0)


def test_a_bad_file_is_rejected_with_its_line_and_never_retried(
    prepared: PreparedService, worker: Proc
) -> None:
    good, bad = TEST_SESSIONS
    lines = estimate_text(ALL_SESSIONS.index(bad)).splitlines()
    lines[3] = "1538000000.3 1.0 2.0 3.0 0.0 0.0 0.0"  # 7 columns: the scorer must name line 4
    archive = zip_archive(
        {
            session_to_filename(good): estimate_text(ALL_SESSIONS.index(good)),
            session_to_filename(bad): "\n".join(lines) + "\n",
        }
    )
    settings = settings_for(prepared.database_url, prepared.broker_url, prepared.root)
    submission_id = create_submission(settings, archive, method="broken-file")

    row = wait_status(prepared.database_url, submission_id, {"rejected", "scored", "failed"}, timeout_s=60)
    assert row.status == SubmissionStatus.REJECTED
    assert row.error is not None and f"{session_to_filename(bad)}:4" in row.error, row.error
    assert row.attempts == 1
    assert row.lease_expires_at is None
    assert _results(prepared.database_url, submission_id) == (0, 0)
    # Give a (wrong) retry time to show up: it would claim again and bump attempts.
    time.sleep(3)
    assert submission_row(prepared.database_url, submission_id).attempts == 1
    log = worker.log()
    assert f"'submission_id': {submission_id}, 'status': 'rejected'" in log
    assert "transient fault" not in log and "Retry in" not in log


def test_a_dropped_database_connection_is_retried_until_the_database_is_back(
    prepared: PreparedService, redis_broker: str, tmp_path: Path
) -> None:
    # Its own broker database: the module's shared worker must not take this task.
    upstream = urlsplit(prepared.database_url)
    proxy = FlakyTcpProxy((upstream.hostname or "127.0.0.1", upstream.port or 5432))
    proxied_url = upstream._replace(netloc=f"{upstream.username}@127.0.0.1:{proxy.port}").geturl()
    env = service_env(proxied_url, redis_broker, tmp_path / "data")
    flaky_worker = _start_worker(env, tmp_path / "logs", "flaky@test")
    try:
        proxy.down()
        settings = settings_for(prepared.database_url, redis_broker, prepared.root)
        submission_id = create_submission(settings, trajectory_archive(scale=1.004), method="during-outage")
        wait_for(
            lambda: f"transient fault scoring submission {submission_id}" in flaky_worker.log(),
            timeout_s=30,
            what="the worker to hit the outage",
        )
        # The claim never committed while the database was away: still queued, nothing burnt.
        row = submission_row(prepared.database_url, submission_id)
        assert (row.status, row.attempts) == ("queued", 0)
        proxy.up()
        row = wait_status(
            prepared.database_url, submission_id, {"scored", "rejected", "failed"}, timeout_s=90
        )
        assert row.status == SubmissionStatus.SCORED, row.error
        assert row.attempts == 1
        assert _results(prepared.database_url, submission_id) == (1, len(TEST_SESSIONS))
        log = flaky_worker.log()
        assert "retry 1/6" in log
        assert proxy.refused >= 1
    finally:
        flaky_worker.stop()
        proxy.close()


def test_only_a_retry_of_the_same_task_takes_over_its_lease(prepared: PreparedService, worker: Proc) -> None:
    settings = settings_for(prepared.database_url, prepared.broker_url, prepared.root)
    submission_id = create_submission(settings, trajectory_archive(scale=1.005), method="lease", send=False)
    first = "w1@host/100/task-abc#0"
    database = Database(prepared.database_url)
    try:
        with database.session() as db:
            row = db.get(Submission, submission_id)
            assert row is not None
            row.status, row.worker_id = SubmissionStatus.RUNNING.value, first
        with database.session() as db:
            assert take_over_lease(db, submission_id, "w3@host/300/task-xyz#1", NOW) is False  # another task
            assert take_over_lease(db, submission_id, first, NOW) is False  # already ours
            # The same message redelivered after its worker died: no take-over, the attempt counts.
            assert take_over_lease(db, submission_id, "w2@other/200/task-abc#0", NOW) is False
            assert take_over_lease(db, submission_id, "w2@other/200/task-abc#1", NOW) is True  # a retry
        assert submission_row(prepared.database_url, submission_id).worker_id == "w2@other/200/task-abc#1"
        with database.session() as db:
            row = db.get(Submission, submission_id)
            assert row is not None
            row.status = SubmissionStatus.WITHDRAWN.value  # keep the shared worker out of it
    finally:
        database.dispose()
    identity = worker_identity("w@h", "t-1", 2)
    assert identity.startswith("w@h/") and identity.endswith("/t-1#2")
