"""`drivebench db backup|restore` on both backends: a whole copy of users, tokens, submissions and
results comes back; refusals are one `error:` line naming what to do."""

from __future__ import annotations

import fcntl
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import psycopg
import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.cli import main
from app.core.db import Database
from app.models import ApiToken, StoredFile, Submission, User
from app.operations.backup import postgres_tool
from tests.service_helpers import load_tiny, make_user, submit, token_for, trajectory_archive


def _snapshot(url: str) -> dict[str, Any]:
    database = Database(url)
    try:
        with database.session() as db:
            return {
                "users": sorted((u.id, u.name, u.password_hash) for u in db.scalars(select(User))),
                "tokens": sorted((t.id, t.token_hash) for t in db.scalars(select(ApiToken))),
                "submissions": sorted(
                    (s.id, s.status, s.archive_file_id) for s in db.scalars(select(Submission))
                ),
                "files": sorted((f.id, f.sha256, bytes(f.data)) for f in db.scalars(select(StoredFile))),
            }
    finally:
        database.dispose()


@pytest.fixture
def filled(db: Session, db_url: str, tmp_path: Path) -> str:
    load_tiny(db, tmp_path / "bench")
    alice = make_user(db, "alice")
    token_for(db, alice)
    submit(db, alice, trajectory_archive())
    return db_url


@pytest.fixture
def empty_target(db_url: str, tmp_path: Path, postgres_admin_url: str) -> Iterator[str]:
    """An empty database of the same backend as `db_url`."""
    if db_url.startswith("sqlite"):
        yield f"sqlite:///{tmp_path / 'restored' / 'drivebench.db'}"
        return
    name = f"drivebench_restore_{uuid.uuid4().hex[:12]}"
    with psycopg.connect(postgres_admin_url, autocommit=True) as conn:
        conn.execute(f"CREATE DATABASE {name}")  # type: ignore[arg-type]
    try:
        yield urlsplit(postgres_admin_url)._replace(path=f"/{name}").geturl()
    finally:
        with psycopg.connect(postgres_admin_url, autocommit=True) as conn:
            conn.execute(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")  # type: ignore[arg-type]


def test_backup_then_restore_into_an_empty_database_gives_back_every_row(
    filled: str, empty_target: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = _snapshot(filled)
    assert before["users"] and before["tokens"] and before["submissions"]
    backup_file = tmp_path / "backups" / "drivebench.backup"
    assert main(["db", "backup", str(backup_file), "--database-url", filled]) == 0
    out = capsys.readouterr().out
    assert out.startswith("backed up ") and "1 submissions" in out and "1 api_tokens" in out
    assert backup_file.is_file() and not backup_file.with_name(backup_file.name + ".partial").exists()

    assert main(["db", "restore", str(backup_file), "--database-url", empty_target]) == 0
    assert capsys.readouterr().out.startswith("restored ")
    assert _snapshot(empty_target) == before

    # A second restore onto the now-filled database is refused, unless forced.
    assert main(["db", "restore", str(backup_file), "--database-url", empty_target]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "--force" in err and "Traceback" not in err
    assert main(["db", "restore", str(backup_file), "--database-url", empty_target, "--force"]) == 0
    assert _snapshot(empty_target) == before


def test_restore_refuses_a_backup_of_the_other_backend_and_a_file_that_is_no_backup(
    filled: str, empty_target: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"not a backup at all")
    assert main(["db", "restore", str(junk), "--database-url", empty_target]) == 2
    assert "neither a SQLite database nor a pg_dump" in capsys.readouterr().err
    other = tmp_path / "other.backup"
    other.write_bytes(
        b"PGDMP" + b"\0" * 64 if empty_target.startswith("sqlite") else b"SQLite format 3\x00" * 4
    )
    assert main(["db", "restore", str(other), "--database-url", empty_target]) == 2
    assert "restore it into the same kind of database" in capsys.readouterr().err


def test_restore_into_a_serve_folder_refuses_while_serve_holds_it_and_marks_first_start_done(
    tmp_path: Path, sqlite_template: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    backup_file = tmp_path / "b.db"
    assert main(["db", "backup", str(backup_file), "--database-url", f"sqlite:///{sqlite_template}"]) == 0
    data_dir = tmp_path / "serve-data"
    data_dir.mkdir()
    with (data_dir / "serve.lock").open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # what a running `serve` holds
        assert main(["db", "restore", str(backup_file), "--data-dir", str(data_dir)]) == 2
        assert "`drivebench serve` is running" in capsys.readouterr().err
        fcntl.flock(lock, fcntl.LOCK_UN)
    assert main(["db", "restore", str(backup_file), "--data-dir", str(data_dir)]) == 0
    assert (data_dir / "drivebench.db").is_file()
    state = json.loads((data_dir / "state.json").read_text(encoding="utf-8"))
    assert {k for k, v in state.items() if v} >= {"benchmark_loaded", "admin_created", "baselines_submitted"}


def test_backup_of_a_missing_sqlite_file_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["db", "backup", str(tmp_path / "x.db"), "--data-dir", str(tmp_path / "nothing")])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no such database file" in err
    assert not (tmp_path / "x.db").exists()


def test_the_postgresql_client_programs_are_found() -> None:
    assert Path(postgres_tool("pg_dump")).name == "pg_dump"
    assert Path(postgres_tool("pg_restore")).name == "pg_restore"
