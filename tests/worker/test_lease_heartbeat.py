"""The renewable lease (issue 9 §4): a scoring worker renews a short lease from a heartbeat thread,
so a worker killed with SIGKILL mid-task gives its submission up within about one lease, and
another worker scores it, exactly once, within two minutes (not after a 900 s lease)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import psycopg
import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.core.db import Database
from app.core.settings import Settings
from app.models import AggregateResult, SessionResult, Submission, SubmissionStatus, utcnow
from app.submissions import lifecycle
from tests.e2e.procs import Proc, alive, descendants, drivebench, wait_for, worker_argv, worker_ready
from tests.e2e.stack import create_submission, service_env, settings_for, wait_status
from tests.service_helpers import TEST_SESSIONS, load_tiny, make_user, submit, trajectory_archive
from tests.worker.conftest import PreparedService
from worker.heartbeat import LeaseHeartbeat

RECOVERY_BOUND_S = 120.0


def _lease_of(database: Database, submission_id: int) -> Submission:
    with database.session() as db:
        row = db.get(Submission, submission_id)
        assert row is not None
        db.expunge(row)
        return row


def test_the_heartbeat_renews_the_lease_until_it_is_lost(
    db: Session, database: Database, tmp_path: Path
) -> None:
    load_tiny(db, tmp_path / "bench")
    sub = submit(db, make_user(db), trajectory_archive())
    settings = Settings(lease_s=1.0, lease_heartbeat_s=0.2)
    claimed_at = utcnow()
    assert lifecycle.claim(db, sub.id, worker_id="w1", now=claimed_at, settings=settings) is None
    db.commit()
    first_expiry = _lease_of(database, sub.id).lease_expires_at
    assert first_expiry is not None
    with LeaseHeartbeat(database, sub.id, "w1", settings) as heartbeat:
        wait_for(lambda: heartbeat.renewals >= 3, timeout_s=30, what="three renewals")
        renewed = _lease_of(database, sub.id).lease_expires_at
        assert renewed is not None and renewed > first_expiry
        # The sweeper re-queues it (as after a long stall): the next beat finds the lease lost.
        with database.session(write=True) as other:
            row = other.get(Submission, sub.id)
            assert row is not None
            lifecycle.requeue(other, row, utcnow())
        wait_for(lambda: heartbeat.lost or None, timeout_s=30, what="the heartbeat to see the lease lost")
    row = _lease_of(database, sub.id)
    assert (row.status, row.worker_id, row.lease_expires_at) == (SubmissionStatus.QUEUED, None, None)


def _result_counts(database_url: str, submission_id: int) -> tuple[int, int]:
    database = Database(database_url)
    try:
        with database.session() as db:
            sessions = db.scalar(select(func.count()).where(SessionResult.submission_id == submission_id))
            aggregates = db.scalar(select(func.count()).where(AggregateResult.submission_id == submission_id))
            return int(sessions or 0), int(aggregates or 0)
    finally:
        database.dispose()


@pytest.mark.services
@pytest.mark.timeout(420)
def test_a_worker_killed_mid_task_is_recovered_by_another_within_two_minutes_exactly_once(
    prepared: PreparedService, redis_broker: str, tmp_path: Path
) -> None:
    # The production defaults (LEASE_S 60, LEASE_HEARTBEAT_S 15, a sweeper loop every 30 s); own
    # broker, so that the module's other workers cannot take the task.
    env = service_env(prepared.database_url, redis_broker, tmp_path / "data")
    settings = settings_for(prepared.database_url, redis_broker, prepared.root)
    assert (settings.lease_s, settings.lease_heartbeat_s) == (60.0, 15.0)
    logs = tmp_path / "logs"
    doomed = Proc("doomed", worker_argv("doomed@test"), env, logs)
    sweeper = Proc("sweeper", drivebench("sweeper"), env, logs)
    rescuer: Proc | None = None
    database = Database(prepared.database_url)
    try:
        wait_for(lambda: worker_ready(doomed), timeout_s=60, what="doomed worker ready")
        # An exclusive lock on the ground-truth table holds the task in its read step (which locks
        # nothing of its submission): it is reliably mid-flight, renewing its lease, when killed.
        with psycopg.connect(prepared.database_url) as blocker:
            blocker.execute("LOCK TABLE ground_truth_arrays IN ACCESS EXCLUSIVE MODE")
            submission_id = create_submission(settings, trajectory_archive(scale=1.009), method="heartbeat")
            running = wait_status(prepared.database_url, submission_id, {"running"}, timeout_s=60)
            claimed_expiry = running.lease_expires_at
            assert claimed_expiry is not None
            wait_for(
                lambda: (
                    (_lease_of(database, submission_id).lease_expires_at or claimed_expiry) > claimed_expiry
                ),
                timeout_s=60,
                what="the heartbeat to renew the lease",
            )
            pool = descendants(doomed.pid)
            os.killpg(doomed.pid, signal.SIGKILL)  # the whole worker, pool processes included
            killed_at = time.monotonic()
            wait_for(lambda: doomed.popen.poll() is not None, timeout_s=10, what="doomed worker to die")
            wait_for(lambda: not any(alive(pid) for pid in pool), timeout_s=10, what="pool processes to die")
            blocker.rollback()
        rescuer = Proc("rescuer", worker_argv("rescuer@test"), env, logs)
        wait_for(lambda: worker_ready(rescuer), timeout_s=60, what="rescuer worker ready")
        remaining_s = RECOVERY_BOUND_S - (time.monotonic() - killed_at)
        row = wait_status(
            prepared.database_url, submission_id, {"scored", "rejected", "failed"}, timeout_s=remaining_s
        )
    finally:
        database.dispose()
        for proc in (rescuer, sweeper, doomed):
            if proc is not None:
                proc.stop()
    print(f"scored by the rescuer {time.monotonic() - killed_at:.0f} s after the kill")  # for -s runs
    assert (row.status, row.attempts) == ("scored", 2)
    assert row.worker_id is not None and row.worker_id.startswith("rescuer@test/")
    assert _result_counts(prepared.database_url, submission_id) == (len(TEST_SESSIONS), 1)
