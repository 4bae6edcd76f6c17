"""The service as real processes: a prepared database, a uvicorn API and Celery workers.

The database is prepared in-process with the same services the CLI uses (migrations, benchmark
loader, accounts); everything after that goes through HTTP and the broker, as in production.
"""

from __future__ import annotations

import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

from app.accounts import service as accounts
from app.benchmarks.folder import read_benchmark
from app.benchmarks.service import load_benchmark
from app.core import migrations
from app.core.db import Database
from app.core.queue import TaskBuffer, TaskQueue
from app.core.settings import Settings
from app.models import Submission
from app.submissions import service as submissions
from app.submissions.schemas import SubmissionCreate
from tests.e2e.procs import Proc, drivebench, free_port, wait_for, worker_argv, worker_ready
from tests.service_helpers import write_tiny_benchmark

TERMINAL = {"scored", "rejected", "failed", "cancelled", "withdrawn"}


def service_env(database_url: str, broker_url: str, data_dir: Path, **extra: str) -> dict[str, str]:
    """The environment a production host gets (plus anything a test overrides, e.g. LEASE_S)."""
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "BROKER_URL", "SECRET_KEY")}
    env.update(
        {
            "ENVIRONMENT": "production",
            "DATABASE_URL": database_url,
            "BROKER_URL": broker_url,
            "SECRET_KEY": secrets.token_urlsafe(48),
            "DATA_DIR": str(data_dir),
            "PYTHONUNBUFFERED": "1",
        }
    )
    env.update(extra)
    return env


def prepare_database(database_url: str, bench_dir: Path, *, user: str = "alice") -> str:
    """Migrate, load the tiny benchmark, create a user; returns a plaintext API token of that user."""
    migrations.upgrade(database_url)
    folder = read_benchmark(write_tiny_benchmark(bench_dir))
    database = Database(database_url)
    try:
        with database.session() as db:
            load_benchmark(db, folder)
            owner = accounts.create_user(db, user, f"{user}@example.org", "correct horse battery staple")
            token = accounts.create_token(db, owner, "e2e", lifetime_days=1).plaintext
    finally:
        database.dispose()
    return token


@dataclass
class Stack:
    env: dict[str, str]
    log_dir: Path
    port: int = field(default_factory=free_port)
    procs: list[Proc] = field(default_factory=list)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start_api(self) -> Proc:
        api = Proc(
            "api", drivebench("api", "--host", "127.0.0.1", "--port", str(self.port)), self.env, self.log_dir
        )
        self.procs.append(api)

        def healthy() -> bool:
            if api.popen.poll() is not None:
                raise AssertionError(f"api exited with {api.popen.returncode}:\n{api.log()[-3000:]}")
            return httpx.get(f"{self.url}/api/v1/health", timeout=5).status_code == 200

        wait_for(healthy, timeout_s=60, what="the API's /api/v1/health")
        return api

    def start_worker(self, node: str, env: dict[str, str] | None = None) -> Proc:
        proc = Proc(node.split("@")[0], worker_argv(node), env or self.env, self.log_dir)
        self.procs.append(proc)
        wait_for(lambda: worker_ready(proc), timeout_s=60, what=f"worker {node} ready")
        return proc

    def health(self) -> dict[str, Any]:
        body: dict[str, Any] = httpx.get(f"{self.url}/api/v1/health", timeout=10).json()
        return body

    def stop(self) -> None:
        for proc in reversed(self.procs):
            proc.stop()


def submit(
    url: str, token: str, archive: bytes, *, track: str, method: str, filename: str = "run.zip"
) -> dict[str, Any]:
    response = httpx.post(
        f"{url}/api/v1/submissions",
        headers={"Authorization": f"Bearer {token}"},
        data={"track": track, "method_name": method, "format": "tum"},
        files={"file": (filename, archive, "application/zip")},
        timeout=60,
    )
    assert response.status_code == 202, response.text
    body: dict[str, Any] = response.json()
    return body


def get_submission(url: str, token: str, submission_id: int) -> dict[str, Any]:
    response = httpx.get(
        f"{url}/api/v1/submissions/{submission_id}", headers={"Authorization": f"Bearer {token}"}, timeout=30
    )
    assert response.status_code == 200, response.text
    body: dict[str, Any] = response.json()
    return body


def wait_terminal(url: str, token: str, ids: list[int], *, timeout_s: float) -> dict[int, dict[str, Any]]:
    """Poll until every submission is in a terminal state; returns the final bodies by id."""
    final: dict[int, dict[str, Any]] = {}

    def all_done() -> bool:
        for submission_id in ids:
            if submission_id not in final:
                body = get_submission(url, token, submission_id)
                if body["status"] in TERMINAL:
                    final[submission_id] = body
        return len(final) == len(ids)

    wait_for(all_done, timeout_s=timeout_s, what=f"{len(ids)} submissions to finish", poll_s=0.5)
    return final


def settings_for(database_url: str, broker_url: str, data_dir: Path, **overrides: Any) -> Settings:
    return Settings(database_url=database_url, broker_url=broker_url, data_dir=data_dir, **overrides)


def create_submission(
    settings: Settings,
    archive: bytes,
    *,
    track: str = "odometry",
    method: str = "method",
    user: str = "alice",
    send: bool = True,
) -> int:
    """A submission created by the same service call as the API's, committed; its task is published
    after the commit (`send=True`) or dropped, as if the message had been lost (`send=False`)."""
    import io

    database = Database(settings.database_url)
    tasks = TaskBuffer()
    try:
        with database.session() as db:
            owner = accounts.get_user_by_name(db, user)
            created = submissions.create_submission(
                db,
                tasks,
                settings,
                owner,
                SubmissionCreate(track=track, method_name=method),
                io.BytesIO(archive),
                "run.zip",
            )
            submission_id = int(created.submission.id)
    finally:
        database.dispose()
    if send:
        queue = TaskQueue(settings.broker_url)
        try:
            assert tasks.flush(queue) == 1
        finally:
            queue.close()
    else:
        tasks.discard()
    return submission_id


def submission_row(database_url: str, submission_id: int) -> Submission:
    database = Database(database_url)
    try:
        with database.session() as db:
            row = db.get(Submission, submission_id)
            assert row is not None
            db.expunge(row)
            return row
    finally:
        database.dispose()


def wait_status(database_url: str, submission_id: int, statuses: set[str], *, timeout_s: float) -> Submission:
    def reached() -> Submission | None:
        row = submission_row(database_url, submission_id)
        return row if row.status in statuses else None

    return wait_for(reached, timeout_s=timeout_s, what=f"submission {submission_id} to be {sorted(statuses)}")
