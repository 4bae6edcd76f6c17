"""Engine set-up: SQLite pragmas, write locks taken up front, UTC datetimes on both backends."""

from __future__ import annotations

import sqlite3
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import pytest
from sqlalchemy import text
from sqlalchemy.orm import Session

from app.core.db import Database, create_db_engine, lock_for_write, session_scope
from app.models import User


def test_sqlite_connections_use_wal_foreign_keys_and_a_busy_timeout(tmp_path: Path) -> None:
    engine = create_db_engine(f"sqlite:///{tmp_path / 'sub' / 'x.db'}")  # parent dir is created
    with engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() == 30000
    engine.dispose()


def test_postgresql_urls_are_driven_by_psycopg3() -> None:
    engine = create_db_engine("postgresql://nobody@127.0.0.1:1/none")
    assert engine.dialect.driver == "psycopg"
    engine.dispose()


def test_lock_for_write_takes_the_sqlite_write_lock_at_begin(database: Database) -> None:
    if not database.url.startswith("sqlite"):
        with database.session() as db:
            lock_for_write(db)  # a no-op on PostgreSQL (rows are locked FOR UPDATE instead)
            assert db.execute(text("SELECT 1")).scalar() == 1
        return
    path = database.url.removeprefix("sqlite:///")
    with database.session() as db:
        lock_for_write(db)
        db.execute(text("SELECT 1"))
        other = sqlite3.connect(path, timeout=0, isolation_level=None)
        with pytest.raises(sqlite3.OperationalError, match="locked"):
            other.execute("BEGIN IMMEDIATE")
        other.close()
    with database.session() as db:
        db.execute(text("SELECT 1"))
        with pytest.raises(RuntimeError, match="before the session's first statement"):
            lock_for_write(db)


def test_foreign_keys_are_enforced(database: Database) -> None:
    from sqlalchemy.exc import IntegrityError

    with pytest.raises(IntegrityError), database.session() as db:
        db.execute(
            text(
                "INSERT INTO api_tokens (user_id, name, prefix, token_hash, created_at) "
                "VALUES (999, 'x', 'p', 'h', CURRENT_TIMESTAMP)"
            )
        )


def test_datetimes_come_back_as_aware_utc(database: Database) -> None:
    stamp = datetime(2026, 5, 1, 14, 30, 0, 123456, tzinfo=timezone(timedelta(hours=2)))
    with database.session() as db:
        db.add(User(name="u", email="u@x", password_hash="h", created_at=stamp))
    with database.session() as db:
        user = db.query(User).one()
        assert user.created_at == stamp
        assert user.created_at.tzinfo is not None and user.created_at.utcoffset() == timedelta(0)
        assert user.created_at.replace(tzinfo=None) == datetime(2026, 5, 1, 12, 30, 0, 123456)


def test_naive_datetimes_are_refused(db: Session) -> None:
    from sqlalchemy.exc import StatementError

    db.add(User(name="n", email="n@x", password_hash="h", created_at=datetime(2026, 1, 1)))
    with pytest.raises(StatementError, match="naive datetime"):
        db.flush()


def test_session_scope_rolls_back_on_error(database: Database) -> None:
    with pytest.raises(ZeroDivisionError), session_scope(database.session_factory) as db:
        db.add(User(name="gone", email="g@x", password_hash="h", created_at=datetime.now(UTC)))
        db.flush()
        _ = 1 / 0
    with database.session() as db:
        assert db.query(User).count() == 0
