"""A backup taken while a real `drivebench serve` scores submissions restores into a fresh data
folder, and `serve` on that folder has every submission, result, user and token that existed when
the backup was taken, none half-written, and goes on to score what was in flight."""

from __future__ import annotations

import hashlib
import re
import subprocess
import sys
import zlib
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import select

from app.core.db import Database
from app.models import AggregateResult, ApiToken, SessionResult, StoredFile, Submission, User
from tests.e2e.procs import ROOT, free_port, wait_for
from tests.e2e.test_embedded_serve import Serve

pytestmark = [pytest.mark.services, pytest.mark.timeout(900)]

CLI = [sys.executable, "-m", "app.cli"]
TERMINAL = {"scored", "rejected", "failed", "cancelled", "withdrawn"}
N_UPLOADS = 8


def _rows(data_dir: Path) -> dict[str, Any]:
    """Everything the test compares, read from a data folder's SQLite file."""
    database = Database(f"sqlite:///{data_dir / 'drivebench.db'}")
    try:
        with database.session() as db:
            files = {f.id: f for f in db.scalars(select(StoredFile))}

            def content_ok(file_id: int) -> bool:
                stored = files.get(file_id)
                if stored is None:
                    return False
                data = bytes(stored.data)
                raw = zlib.decompress(data) if stored.compression == "zlib" else data
                return hashlib.sha256(raw).hexdigest() == stored.sha256

            return {
                "users": {u.id: (u.name, u.password_hash) for u in db.scalars(select(User))},
                "tokens": {t.id: t.token_hash for t in db.scalars(select(ApiToken))},
                "submissions": {
                    s.id: (s.status, content_ok(s.archive_file_id)) for s in db.scalars(select(Submission))
                },
                "aggregates": {
                    (a.submission_id, a.gt_version_id, a.scorer_version): a.metrics
                    for a in db.scalars(select(AggregateResult))
                },
                "sessions": {
                    (r.submission_id, r.session_id, r.gt_version_id, r.scorer_version): r.metrics
                    for r in db.scalars(select(SessionResult))
                },
            }
    finally:
        database.dispose()


def _status(url: str, token: str, submission_id: int) -> dict[str, Any]:
    response = httpx.get(
        f"{url}/api/v1/submissions/{submission_id}", headers={"Authorization": f"Bearer {token}"}, timeout=30
    )
    assert response.status_code == 200, response.text
    body: dict[str, Any] = response.json()
    return body


def test_a_backup_taken_while_scoring_restores_whole_into_a_fresh_serve(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Short lease and resend interval: what was in flight at the backup is scored again quickly
    # by the restored service (a `running` row's lease belongs to a worker that is gone there).
    monkeypatch.setenv("LEASE_S", "45")
    monkeypatch.setenv("QUEUED_RESEND_S", "4")
    data_dir = tmp_path / "data"
    serve = Serve(data_dir, free_port())
    backup_file = tmp_path / "backups" / "drivebench.db.backup"
    try:
        token = serve.line_with("api token:", timeout_s=300).split("api token:")[1].strip()
        archives = sorted((data_dir / "benchmark" / "baselines" / "odometry").glob("*.zip"))
        assert archives
        ids = []
        for index in range(N_UPLOADS):
            archive = archives[index % len(archives)]
            response = httpx.post(
                f"{serve.url}/api/v1/submissions",
                headers={"Authorization": f"Bearer {token}"},
                data={"track": "odometry", "method_name": f"backup-{index}", "format": "tum"},
                files={"file": (archive.name, archive.read_bytes(), "application/zip")},
                timeout=60,
            )
            assert response.status_code == 202, response.text
            ids.append(int(response.json()["id"]))

        before = _rows(data_dir)  # all committed before the backup starts: all must come back
        assert any(status not in TERMINAL for status, _ok in before["submissions"].values()), (
            "nothing was in flight when the backup started"
        )
        done = subprocess.run(
            [*CLI, "db", "backup", str(backup_file), "--data-dir", str(data_dir)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith("backed up sqlite database to")
        after = _rows(data_dir)  # nothing committed after this can be in the backup

        for submission_id in ids:
            wait_for(
                lambda i=submission_id: _status(serve.url, token, i)["status"] in TERMINAL,
                timeout_s=240,
                what=f"submission {submission_id} to finish on the original serve",
            )
    finally:
        serve.stop()
        serve.kill()

    restored_dir = tmp_path / "restored"
    done = subprocess.run(
        [*CLI, "db", "restore", str(backup_file), "--data-dir", str(restored_dir)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    restored = _rows(restored_dir)

    # Every user and token that existed at the backup, exactly; nothing from after it.
    assert before["users"].items() <= restored["users"].items() <= after["users"].items()
    assert before["tokens"].items() <= restored["tokens"].items() <= after["tokens"].items()
    # Every submission of before, each with its archive intact, and none the backup could not see.
    assert set(before["submissions"]) <= set(restored["submissions"]) <= set(after["submissions"])
    assert all(ok for _status_, ok in restored["submissions"].values())
    # Nothing half-written: a submission is scored in the copy exactly when its results are there,
    # all of them, as they were in the original.
    scored = {i for i, (status, _ok) in restored["submissions"].items() if status == "scored"}
    assert {key[0] for key in restored["aggregates"]} == scored
    assert restored["aggregates"].items() <= after["aggregates"].items()
    assert restored["sessions"].items() <= after["sessions"].items()
    for submission_id in scored:
        original = {k: v for k, v in after["sessions"].items() if k[0] == submission_id}
        copied = {k: v for k, v in restored["sessions"].items() if k[0] == submission_id}
        assert copied == original, submission_id
    for submission_id, (status, _ok) in before["submissions"].items():
        if status == "scored":
            assert submission_id in scored

    # `serve` on the restored folder: no first start, the old token works, every submission is
    # there, and what was in flight at the backup gets scored.
    again = Serve(restored_dir, free_port())
    try:
        again.line_with("drivebench is running at", timeout_s=180)
        output = again.output()
        assert "generating the demo benchmark" not in output and "admin account created" not in output
        assert "submitted baseline" not in output
        for submission_id in restored["submissions"]:
            body = _status(again.url, token, submission_id)
            if submission_id in scored:
                assert body["status"] == "scored" and body["results"]["sessions"]
        for submission_id in ids:
            if submission_id in restored["submissions"]:
                wait_for(
                    lambda i=submission_id: _status(again.url, token, i)["status"] in TERMINAL,
                    timeout_s=240,
                    what=f"submission {submission_id} to be scored by the restored serve",
                )
                assert _status(again.url, token, submission_id)["status"] == "scored"
        # Under serve every child shares one metrics folder: the API's scrape shows the worker's.
        metrics = httpx.get(f"{again.url}/-/metrics", timeout=30).text
        assert re.search(
            r'^drivebench_worker_heartbeats_total\{worker="worker1@[^"]+"\} [1-9]', metrics, re.M
        )
        assert again.stop() == 0
    finally:
        again.kill()
