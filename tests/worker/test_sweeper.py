"""The sweeper with a real worker process (PostgreSQL + Redis): nothing submitted is ever lost.

- a `queued` submission whose message was never sent is sent by `drivebench sweeper --once` and
  scored by the worker;
- a `running` submission whose worker was killed with SIGKILL mid-task (its lease expires) is
  re-queued and scored by another worker, with its attempts counted;
- after MAX_ATTEMPTS claims it is `failed` with the reason, and the failure does not use quota.
"""

from __future__ import annotations

import os
import signal
import subprocess
from collections.abc import Iterator
from datetime import timedelta
from pathlib import Path

import psycopg
import pytest

from app.accounts import service as accounts
from app.core.db import Database
from app.core.queue import SCORE_SUBMISSION_TASK, TaskQueue
from app.models import StoredFile, Submission, SubmissionStatus, utcnow
from app.submissions import service as submissions
from tests.e2e.procs import ROOT, Proc, alive, descendants, drivebench, wait_for, worker_argv, worker_ready
from tests.e2e.stack import create_submission, service_env, settings_for, submission_row, wait_status
from tests.service_helpers import trajectory_archive
from tests.worker.conftest import PreparedService
from worker.sweeper import sweep_once

pytestmark = [pytest.mark.services, pytest.mark.timeout(240)]

MAX_ATTEMPTS = 3


@pytest.fixture(scope="module")
def worker(prepared: PreparedService) -> Iterator[Proc]:
    env = service_env(prepared.database_url, prepared.broker_url, prepared.root / "data")
    proc = Proc("sweeper-worker", worker_argv("sweep@test"), env, prepared.root / "logs")
    wait_for(lambda: worker_ready(proc), timeout_s=60, what="worker ready")
    yield proc
    proc.stop()


def _update(database_url: str, submission_id: int, **values: object) -> None:
    database = Database(database_url)
    try:
        with database.session() as db:
            row = db.get(Submission, submission_id)
            assert row is not None
            for key, value in values.items():
                setattr(row, key, value)
    finally:
        database.dispose()


def _remaining_today(database_url: str, track: str = "odometry") -> int | None:
    database = Database(database_url)
    try:
        with database.session() as db:
            user = accounts.get_user_by_name(db, "alice")
            return submissions.quota_for(db, user, track).remaining_day
    finally:
        database.dispose()


def test_a_queued_submission_whose_message_was_lost_is_sent_and_scored(
    prepared: PreparedService, worker: Proc
) -> None:
    settings = settings_for(prepared.database_url, prepared.broker_url, prepared.root)
    submission_id = create_submission(settings, trajectory_archive(scale=1.006), method="lost", send=False)
    # Nothing was published: the worker never hears of it, however long we wait.
    assert submission_row(prepared.database_url, submission_id).status == "queued"
    _update(prepared.database_url, submission_id, last_sent_at=utcnow() - timedelta(seconds=301))

    env = service_env(prepared.database_url, prepared.broker_url, prepared.root / "data")
    result = subprocess.run(
        drivebench("sweeper", "--once"), env=env, cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert f"'resent': [{submission_id}]" in result.stderr

    row = wait_status(prepared.database_url, submission_id, {"scored", "rejected", "failed"}, timeout_s=60)
    assert (row.status, row.attempts) == ("scored", 1)
    # The re-send bumped last_sent_at, so an immediate second pass sends nothing.
    again = subprocess.run(
        drivebench("sweeper", "--once"), env=env, cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert again.returncode == 0 and "resent" not in again.stderr


def test_a_submission_whose_worker_was_killed_mid_task_is_requeued_and_scored(
    prepared: PreparedService, redis_broker: str, tmp_path: Path
) -> None:
    # Own broker (the module's worker must not take this task). The test holds an exclusive lock on
    # the results table: the worker's claim commits, then its scoring transaction blocks on the lock,
    # so the task is reliably mid-flight when the worker is killed with SIGKILL.
    settings = settings_for(prepared.database_url, redis_broker, prepared.root, lease_s=30.0)
    env = service_env(prepared.database_url, redis_broker, tmp_path / "data", LEASE_S="30")
    doomed = Proc("doomed", worker_argv("doomed@test"), env, tmp_path / "logs")
    wait_for(lambda: worker_ready(doomed), timeout_s=60, what="doomed worker ready")
    with psycopg.connect(prepared.database_url) as blocker:
        blocker.execute("LOCK TABLE session_results IN ACCESS EXCLUSIVE MODE")
        submission_id = create_submission(settings, trajectory_archive(scale=1.007), method="killed")
        wait_status(prepared.database_url, submission_id, {"running"}, timeout_s=60)
        pool = descendants(doomed.pid)
        assert pool, "the prefork worker has a pool process"
        os.killpg(doomed.pid, signal.SIGKILL)  # the whole worker, pool processes included
        wait_for(lambda: doomed.popen.poll() is not None, timeout_s=10, what="doomed worker to die")
        wait_for(lambda: not any(alive(pid) for pid in pool), timeout_s=10, what="pool processes to die")
        blocker.rollback()

    row = submission_row(prepared.database_url, submission_id)
    assert (row.status, row.attempts) == ("running", 1)
    assert row.worker_id is not None and row.worker_id.startswith("doomed@test/")
    # The lease is still live: the sweeper leaves the submission alone.
    database = Database(prepared.database_url)
    queue = TaskQueue(redis_broker)
    sent: list[int] = []

    def send(sid: int) -> None:
        sent.append(sid)
        queue.send(SCORE_SUBMISSION_TASK, [sid])

    try:
        assert sweep_once(database, settings, send).resent == ()
        # Expire it (as 30 s would), then sweep: re-queued and sent to a healthy worker.
        _update(prepared.database_url, submission_id, lease_expires_at=utcnow() - timedelta(seconds=1))
        report = sweep_once(database, settings, send)
    finally:
        database.dispose()
        queue.close()
    assert report.resent == (submission_id,) and sent == [submission_id]
    assert submission_row(prepared.database_url, submission_id).status == "queued"

    rescuer = Proc("rescuer", worker_argv("rescuer@test"), env, tmp_path / "logs")
    try:
        wait_for(lambda: worker_ready(rescuer), timeout_s=60, what="rescuer worker ready")
        # The message sent by the sweeper above went to Redis before the rescuer started: it waits.
        row = wait_status(
            prepared.database_url, submission_id, {"scored", "rejected", "failed"}, timeout_s=60
        )
    finally:
        rescuer.stop()
    assert (row.status, row.attempts) == ("scored", 2)
    assert row.worker_id is not None and row.worker_id.startswith("rescuer@test/")


def test_after_max_attempts_a_submission_fails_with_its_reason_without_using_quota(
    prepared: PreparedService,
) -> None:
    settings = settings_for(
        prepared.database_url, prepared.broker_url, prepared.root, max_attempts=MAX_ATTEMPTS
    )
    before = _remaining_today(prepared.database_url)
    submission_id = create_submission(settings, trajectory_archive(scale=1.008), method="doomed", send=False)
    assert before is not None and _remaining_today(prepared.database_url) == before - 1
    _update(
        prepared.database_url,
        submission_id,
        status=SubmissionStatus.RUNNING.value,
        attempts=MAX_ATTEMPTS,
        worker_id="gone@host/1/task-1#0",
        lease_expires_at=utcnow() - timedelta(seconds=5),
    )
    database = Database(prepared.database_url)
    sent: list[int] = []
    try:
        report = sweep_once(database, settings, sent.append)
    finally:
        database.dispose()
    assert report.failed == (submission_id,) and sent == []
    row = submission_row(prepared.database_url, submission_id)
    assert row.status == SubmissionStatus.FAILED
    assert row.error is not None
    assert f"after {MAX_ATTEMPTS} attempts" in row.error and "gone@host/1/task-1#0" in row.error
    # A system fault never counts against the user.
    assert _remaining_today(prepared.database_url) == before


def test_celery_beat_schedules_the_sweep_on_the_workers(
    prepared: PreparedService, redis_broker: str, tmp_path: Path
) -> None:
    # `drivebench sweeper --beat` (the compose `beat` service): beat sends `submissions.sweep`
    # every max(1, QUEUED_RESEND_S / 2) s; a worker runs it and the lost submission gets scored.
    env = service_env(prepared.database_url, redis_broker, tmp_path / "data", QUEUED_RESEND_S="2")
    settings = settings_for(prepared.database_url, redis_broker, prepared.root)
    submission_id = create_submission(settings, trajectory_archive(scale=1.009), method="beat", send=False)
    beat = Proc(
        "beat", drivebench("sweeper", "--beat", "--schedule", str(tmp_path / "beat.db")), env, tmp_path
    )
    worker = Proc("beat-worker", worker_argv("beat@test"), env, tmp_path / "logs")
    try:
        wait_for(lambda: worker_ready(worker), timeout_s=60, what="worker ready")
        row = wait_status(prepared.database_url, submission_id, {"scored", "failed"}, timeout_s=60)
        assert (row.status, row.attempts) == ("scored", 1)
        assert "Sending due task sweep-submissions (submissions.sweep)" in beat.log()
        assert f"'resent': [{submission_id}]" in worker.log()
    finally:
        beat.stop()
        worker.stop()


def test_a_submission_that_keeps_crashing_its_task_fails_after_max_attempts(
    prepared: PreparedService, redis_broker: str, tmp_path: Path
) -> None:
    # Corrupt storage is no bad input and no transient fault: each claim crashes, the task ends its
    # lease, the sweeper loop re-queues it, and the third crash makes it `failed`, quota untouched.
    env = service_env(prepared.database_url, redis_broker, tmp_path / "data", MAX_ATTEMPTS=str(MAX_ATTEMPTS))
    settings = settings_for(prepared.database_url, redis_broker, prepared.root)
    before = _remaining_today(prepared.database_url)
    submission_id = create_submission(settings, trajectory_archive(scale=1.01), method="corrupt", send=False)
    # Sent only once the file is corrupted (below), as the API would have sent it.
    row = submission_row(prepared.database_url, submission_id)
    database = Database(prepared.database_url)
    try:
        with database.session() as db:
            stored = db.get(StoredFile, row.archive_file_id)
            assert stored is not None
            stored.data = b"this is not zlib data"
    finally:
        database.dispose()
    queue = TaskQueue(redis_broker)
    try:
        queue.send(SCORE_SUBMISSION_TASK, [submission_id])
    finally:
        queue.close()

    worker = Proc("crash-worker", worker_argv("crash@test"), env, tmp_path / "logs")
    sweeper = Proc("sweeper", drivebench("sweeper", "--interval", "0.5"), env, tmp_path / "logs")
    try:
        wait_for(lambda: worker_ready(worker), timeout_s=60, what="worker ready")
        row = wait_status(
            prepared.database_url, submission_id, {"failed", "scored", "rejected"}, timeout_s=90
        )
    finally:
        sweeper.stop()
        worker.stop()
    assert row.status == SubmissionStatus.FAILED
    assert row.attempts == MAX_ATTEMPTS
    assert row.error is not None and f"after {MAX_ATTEMPTS} attempts" in row.error
    assert worker.log().count(f"scoring submission {submission_id} failed (not retried by this task)") == 3
    assert _remaining_today(prepared.database_url) == before


def test_a_redelivered_message_after_a_lost_pool_process_does_not_loop(
    prepared: PreparedService, redis_broker: str, tmp_path: Path
) -> None:
    # The pool process dies mid-task (as under the OOM killer): Celery requeues the message
    # (task_reject_on_worker_lost) and the worker takes it again. That redelivery must find the
    # live lease and back off; only the sweeper, after the lease, starts a new (counted) attempt.
    settings = settings_for(prepared.database_url, redis_broker, prepared.root)
    env = service_env(prepared.database_url, redis_broker, tmp_path / "data")
    worker = Proc("oom-worker", worker_argv("oom@test"), env, tmp_path / "logs")
    try:
        wait_for(lambda: worker_ready(worker), timeout_s=60, what="worker ready")
        with psycopg.connect(prepared.database_url) as blocker:
            blocker.execute("LOCK TABLE session_results IN ACCESS EXCLUSIVE MODE")
            submission_id = create_submission(settings, trajectory_archive(scale=1.011), method="oom")
            wait_status(prepared.database_url, submission_id, {"running"}, timeout_s=60)
            (pool_pid,) = descendants(worker.pid)
            os.kill(pool_pid, signal.SIGKILL)
            wait_for(lambda: "WorkerLostError" in worker.log(), timeout_s=30, what="the pool process loss")
            # Let the dead process's server backend finish and notice its client is gone (it
            # releases the row lock of its scoring transaction then).
            blocker.rollback()
        wait_for(lambda: "'action': 'busy'" in worker.log(), timeout_s=60, what="the redelivery to back off")
        row = submission_row(prepared.database_url, submission_id)
        assert (row.status, row.attempts) == ("running", 1)
        assert "WorkerLostError" in worker.log()

        _update(prepared.database_url, submission_id, lease_expires_at=utcnow() - timedelta(seconds=1))
        database = Database(prepared.database_url)
        queue = TaskQueue(redis_broker)
        try:
            report = sweep_once(database, settings, lambda sid: queue.send(SCORE_SUBMISSION_TASK, [sid]))
        finally:
            database.dispose()
            queue.close()
        assert report.resent == (submission_id,)
        row = wait_status(prepared.database_url, submission_id, {"scored", "failed"}, timeout_s=60)
        assert (row.status, row.attempts) == ("scored", 2)
    finally:
        worker.stop()
