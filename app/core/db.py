"""Database engine and sessions, created per process (never at import).

`create_db_engine(url)` builds an engine for SQLite (embedded default) or PostgreSQL (production).
On SQLite every connection gets WAL journaling (readers never block the writer), enforced foreign
keys and a busy timeout (`DATABASE_BUSY_TIMEOUT_S`: how long it waits for another writer's lock),
and SQLAlchemy (not the driver) emits `BEGIN`, so that a transaction can ask for the write lock up
front with `BEGIN IMMEDIATE` (see `lock_for_write`). A writer that starts with a plain `BEGIN`, reads,
then writes can fail at once on a lock upgrade when another writer committed in between (WAL's
`SQLITE_BUSY_SNAPSHOT`, which no busy timeout waits out): every writer outside a request therefore
opens its session with `Database.session(write=True)`. `is_database_busy` tells a lock that was not
freed in time from other operational errors.

Exactly two places commit: the API's request session dependency (`app.core.deps`) and the worker's
session scope (`session_scope` here). Services and repositories never commit.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from sqlalchemy import Engine, create_engine, event, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker

from app.core.settings import Settings

DEFAULT_BUSY_TIMEOUT_S = 30.0
_SQLITE_BEGIN_OPTION = "drivebench_sqlite_begin"


DEFAULT_POOL_SIZE = 8
DEFAULT_POOL_TIMEOUT_S = 15.0


def create_db_engine(
    url: str,
    *,
    echo: bool = False,
    pool_size: int = DEFAULT_POOL_SIZE,
    pool_timeout_s: float = DEFAULT_POOL_TIMEOUT_S,
    busy_timeout_s: float = DEFAULT_BUSY_TIMEOUT_S,
) -> Engine:
    """An engine for `url`: `sqlite:///path` or `postgresql://...` (always driven by psycopg 3).

    Both backends get a fixed pool of `pool_size` connections and no overflow: the API admits as
    many requests to the database at once (`app.core.deps.db_slot`), so a request never waits for
    a connection inside a thread. `busy_timeout_s`: how long a SQLite connection waits for the
    write lock (unused on PostgreSQL, whose row locks wait for their holder's short transaction)."""
    parsed = make_url(url)
    if parsed.drivername in ("postgresql", "postgres"):
        parsed = parsed.set(drivername="postgresql+psycopg")
    if parsed.get_backend_name() == "sqlite":
        database = parsed.database or ""
        if database and database != ":memory:" and not database.startswith("file:"):
            from pathlib import Path

            Path(database).parent.mkdir(parents=True, exist_ok=True)
        in_memory = not database or database == ":memory:" or "mode=memory" in database
        pool_args: dict[str, Any] = (
            {} if in_memory else {"pool_size": pool_size, "max_overflow": 0, "pool_timeout": pool_timeout_s}
        )
        engine = create_engine(
            parsed,
            echo=echo,
            connect_args={"check_same_thread": False, "timeout": busy_timeout_s},
            **pool_args,
        )
        _configure_sqlite(engine, busy_timeout_ms=max(1, round(busy_timeout_s * 1000)))
        return engine
    return create_engine(
        parsed,
        echo=echo,
        pool_pre_ping=True,
        pool_size=pool_size,
        max_overflow=0,
        pool_timeout=pool_timeout_s,
    )


def _configure_sqlite(engine: Engine, *, busy_timeout_ms: int) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Autocommit at the driver level: SQLAlchemy's "begin" event below emits BEGIN itself, so the
        # driver's implicit, late BEGIN (which breaks SAVEPOINT and lock upgrades) never happens.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute(f"PRAGMA busy_timeout={busy_timeout_ms}")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Any) -> None:
        mode = conn.get_execution_options().get(_SQLITE_BEGIN_OPTION, "DEFERRED")
        conn.exec_driver_sql(f"BEGIN {mode}")


_BUSY_MESSAGES = ("database is locked", "database table is locked", "database is busy")


def is_database_busy(exc: BaseException) -> bool:
    """True when `exc` is SQLite's "database is locked" (the busy timeout passed, or a lock upgrade
    failed): the write can simply be retried later. Other operational errors (a database that is
    down or unreachable) are not "busy"."""
    if not isinstance(exc, OperationalError):
        return False
    message = str(exc.orig if exc.orig is not None else exc).lower()
    return any(text in message for text in _BUSY_MESSAGES)


def is_sqlite(db: Session) -> bool:
    bind = db.get_bind()
    return bind.dialect.name == "sqlite"


def lock_for_write(db: Session) -> None:
    """Make the session's transaction a writer from its first statement.

    SQLite: starts the transaction with `BEGIN IMMEDIATE`, which takes the database write lock now
    (waiting up to the busy timeout), so that a read-check-write sequence (quota counting) cannot
    interleave with another writer. Must be called before the session runs any statement.
    PostgreSQL: nothing to do here; repositories lock the rows they guard with SELECT ... FOR UPDATE.
    """
    if not is_sqlite(db):
        return
    if db.in_transaction():
        raise RuntimeError("lock_for_write() must be called before the session's first statement")
    db.connection(execution_options={_SQLITE_BEGIN_OPTION: "IMMEDIATE"})


def create_session_factory(engine: Engine) -> sessionmaker[Session]:
    """Sessions that keep loaded attributes after commit (responses are built after the commit)."""
    return sessionmaker(bind=engine, expire_on_commit=False, autoflush=True)


@contextmanager
def session_scope(factory: sessionmaker[Session]) -> Iterator[Session]:
    """One unit of work outside a request (worker task, CLI command): commit on success, else roll back."""
    db = factory()
    try:
        yield db
        db.commit()
    except BaseException:
        db.rollback()
        raise
    finally:
        db.close()


def ping(db: Session) -> None:
    """Raises if the database cannot answer a trivial query."""
    db.execute(text("SELECT 1"))


class Database:
    """A process's engine and session factory, created lazily from a URL on first use.

    The API creates one in its lifespan, the worker in `worker_process_init`, the CLI per command.
    """

    def __init__(
        self,
        url: str,
        *,
        echo: bool = False,
        busy_timeout_s: float = DEFAULT_BUSY_TIMEOUT_S,
        pool_size: int = DEFAULT_POOL_SIZE,
        pool_timeout_s: float = DEFAULT_POOL_TIMEOUT_S,
    ) -> None:
        self.url = url
        self.echo = echo
        self.busy_timeout_s = busy_timeout_s
        self.pool_size = pool_size
        self.pool_timeout_s = pool_timeout_s
        self._engine: Engine | None = None
        self._factory: sessionmaker[Session] | None = None
        self._lock = threading.Lock()

    @property
    def engine(self) -> Engine:
        with self._lock:
            if self._engine is None:
                self._engine = create_db_engine(
                    self.url,
                    echo=self.echo,
                    busy_timeout_s=self.busy_timeout_s,
                    pool_size=self.pool_size,
                    pool_timeout_s=self.pool_timeout_s,
                )
                self._factory = create_session_factory(self._engine)
            return self._engine

    @property
    def session_factory(self) -> sessionmaker[Session]:
        self.engine  # noqa: B018 - creates the factory on first use
        assert self._factory is not None
        return self._factory

    @classmethod
    def from_settings(cls, settings: Settings) -> Database:
        return cls(
            settings.database_url,
            echo=settings.sql_echo,
            busy_timeout_s=settings.database_busy_timeout_s,
            pool_size=settings.db_pool_size,
            pool_timeout_s=settings.db_wait_s,
        )

    @contextmanager
    def session(self, *, write: bool = False) -> Iterator[Session]:
        """One committed unit of work; `write=True` takes SQLite's write lock first (`lock_for_write`),
        as every session that writes should, so that it cannot fail on a lock upgrade."""
        with session_scope(self.session_factory) as db:
            if write:
                lock_for_write(db)
            yield db

    def dispose(self) -> None:
        with self._lock:
            if self._engine is not None:
                self._engine.dispose()
            self._engine = None
            self._factory = None
