"""A SQLite database locked by another writer for longer than the busy timeout: a request gets
503 `database_busy` with Retry-After, a CLI command one `error:` line and exit 75; nothing is
written and nobody sees a traceback. A lock released within the timeout is simply waited for."""

from __future__ import annotations

import shutil
import sqlite3
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import select

from app.cli import main as cli_main
from app.core.db import Database, is_database_busy
from app.core.errors import EXIT_TRY_AGAIN
from app.core.settings import Settings, get_settings
from app.models import User
from tests.conftest import TEST_SECRET


@pytest.fixture
def sqlite_url(sqlite_template: Path, tmp_path: Path) -> str:
    path = tmp_path / "busy.db"
    shutil.copyfile(sqlite_template, path)
    return f"sqlite:///{path}"


@pytest.fixture
def write_lock(sqlite_url: str) -> Iterator[sqlite3.Connection]:
    """Another process's writer holding SQLite's write lock until the test ends."""
    holder = sqlite3.connect(
        sqlite_url.removeprefix("sqlite:///"), isolation_level=None, check_same_thread=False
    )
    holder.execute("BEGIN IMMEDIATE")
    try:
        yield holder
    finally:
        holder.execute("ROLLBACK")
        holder.close()


def _users(url: str) -> list[str]:
    database = Database(url)
    try:
        with database.session() as db:
            return list(db.scalars(select(User.name)).all())
    finally:
        database.dispose()


def test_a_request_that_cannot_get_the_lock_is_503_database_busy_with_retry_after(
    sqlite_url: str, broker_url: str, write_lock: sqlite3.Connection, tmp_path: Path
) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app

    settings = Settings(
        environment="test",
        secret_key=TEST_SECRET,
        data_dir=tmp_path / "data",
        database_url=sqlite_url,
        broker_url=broker_url,
        database_busy_timeout_s=0.3,
    )
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        response = client.post("/api/v1/tokens", json={"name": "t", "login": "alice", "password": "x" * 12})
    assert response.status_code == 503, response.text
    assert response.json()["error"] == "database_busy"
    assert "retry" in response.json()["detail"]
    assert int(response.headers["Retry-After"]) >= 1


def test_a_cli_command_that_cannot_get_the_lock_prints_one_error_line_and_exits_75(
    sqlite_url: str,
    write_lock: sqlite3.Connection,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setenv("DATABASE_URL", sqlite_url)
    monkeypatch.setenv("DATABASE_BUSY_TIMEOUT_S", "0.3")
    get_settings.cache_clear()
    try:
        code = cli_main(["user", "create", "bob", "--email", "bob@example.org", "--password", "password-123"])
    finally:
        get_settings.cache_clear()
    captured = capsys.readouterr()
    assert code == EXIT_TRY_AGAIN
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: the database is busy"), captured.err
    assert "Traceback" not in captured.err + captured.out
    assert _users(sqlite_url) == []  # WAL: a reader is not blocked by the writer


def test_a_lock_released_within_the_busy_timeout_is_waited_for(
    sqlite_url: str,
    write_lock: sqlite3.Connection,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setenv("DATABASE_URL", sqlite_url)
    monkeypatch.setenv("DATABASE_BUSY_TIMEOUT_S", "20")

    def release_soon() -> None:
        time.sleep(0.5)
        write_lock.execute("ROLLBACK")
        write_lock.execute("BEGIN")  # deferred: takes no lock; the fixture's ROLLBACK ends it

    releaser = threading.Thread(target=release_soon)
    get_settings.cache_clear()
    try:
        releaser.start()
        code = cli_main(["user", "create", "bob", "--email", "bob@example.org", "--password", "password-123"])
    finally:
        releaser.join()
        get_settings.cache_clear()
    assert code == 0, capsys.readouterr().err
    assert _users(sqlite_url) == ["bob"]


def test_only_a_lock_counts_as_busy() -> None:
    from sqlalchemy.exc import OperationalError

    locked = OperationalError("INSERT ...", {}, sqlite3.OperationalError("database is locked"))
    down = OperationalError("SELECT 1", {}, Exception("connection refused"))
    assert is_database_busy(locked) and not is_database_busy(down)
    assert not is_database_busy(ValueError("database is locked"))
