"""Backups that restore: `drivebench db backup FILE` and `drivebench db restore FILE`.

SQLite (the embedded default): SQLite's online backup API copies the database page by page in one
step, inside one read transaction, so the copy is a transaction-consistent snapshot even while
`serve` writes (WAL: readers never block the writer, the writer never blocks the reader). A
submission committed before the snapshot is in it whole (its archive, its results); one committed
after it is not in it at all. The copy is written to `FILE.partial`, checked (`PRAGMA
integrity_check`, a migrated schema) and only then renamed to FILE, so a FILE always is a whole backup.

PostgreSQL: `pg_dump --format=custom` (a consistent snapshot too: pg_dump runs in one repeatable-read
transaction) and `pg_restore --single-transaction --exit-on-error --no-owner`, so a restore either
lands whole or not at all. The client programs come from PATH or `/usr/lib/postgresql/*/bin`
(the newest), and must be at least the server's major version.

Restoring refuses a target that already holds a schema unless `force=True` (then it is replaced), and
refuses a SQLite file that a running `serve` holds (its `serve.lock`).
"""

from __future__ import annotations

import contextlib
import fcntl
import glob
import os
import shutil
import sqlite3
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import func, inspect, select
from sqlalchemy.engine import make_url

from app.core.db import Database
from app.core.errors import UserError

SQLITE_MAGIC = b"SQLite format 3\x00"
PGDUMP_MAGIC = b"PGDMP"
#: Tables whose row counts a backup/restore reports (what an operator checks first).
COUNTED_TABLES = ("users", "api_tokens", "submissions", "aggregate_results", "session_results")


class BackupError(UserError):
    """A backup or restore that cannot be done as asked; the message says why and what to do."""


@dataclass(frozen=True)
class BackupReport:
    backend: str
    path: Path
    size_bytes: int
    revision: str | None
    rows: dict[str, int]

    def summary(self, verb: str) -> str:
        counts = ", ".join(f"{n} {table}" for table, n in self.rows.items())
        return (
            f"{verb} {self.backend} database {'to' if verb == 'backed up' else 'from'} {self.path} "
            f"({self.size_bytes} bytes, revision {self.revision or 'none'}): {counts}"
        )


def _sqlite_path(url: str) -> Path:
    database = make_url(url).database or ""
    if not database or database == ":memory:" or database.startswith("file:"):
        raise BackupError(f"{url}: only a SQLite database file can be backed up or restored")
    return Path(database)


def _libpq_url(url: str) -> str:
    """The URL as libpq (pg_dump) reads it: no SQLAlchemy `+driver` suffix."""
    parsed = make_url(url)
    return parsed.set(drivername="postgresql").render_as_string(hide_password=False)


def _counts(url: str) -> tuple[str | None, dict[str, int]]:
    """(Alembic revision, row counts of COUNTED_TABLES) of the database at `url`."""
    from app.core import migrations
    from app.models import Base

    database = Database(url)
    try:
        with database.engine.connect() as conn:
            revision = migrations.current_revision(conn)
            present = set(inspect(conn).get_table_names())
            rows = {}
            for name in COUNTED_TABLES:
                if name in present:
                    table = Base.metadata.tables[name]
                    rows[name] = int(conn.execute(select(func.count()).select_from(table)).scalar_one())
    finally:
        database.dispose()
    return revision, rows


def _has_schema(url: str) -> bool:
    database = Database(url)
    try:
        with database.engine.connect() as conn:
            return bool(set(inspect(conn).get_table_names()) - {"sqlite_sequence"})
    finally:
        database.dispose()


def _check_sqlite_copy(path: Path) -> None:
    with contextlib.closing(sqlite3.connect(path)) as conn:
        result = conn.execute("PRAGMA integrity_check").fetchone()
        if result is None or result[0] != "ok":
            raise BackupError(f"{path}: the copy fails SQLite's integrity check ({result}); nothing kept")
        tables = {row[0] for row in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if "alembic_version" not in tables:
        raise BackupError(f"{path}: not a drivebench database (no alembic_version table)")


def backup_sqlite(url: str, out: Path) -> BackupReport:
    source = _sqlite_path(url)
    if not source.is_file():
        raise BackupError(f"{source}: no such database file (check --data-dir / DATABASE_URL)")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    partial.unlink(missing_ok=True)
    # The busy timeout covers a writer holding the lock at the instant the read transaction starts.
    with (
        contextlib.closing(sqlite3.connect(source, timeout=30)) as src,
        contextlib.closing(sqlite3.connect(partial)) as dst,
    ):
        src.backup(dst, pages=-1)  # one step: one read transaction, one consistent snapshot
        # A single self-contained file (no -wal beside it), whatever mode the source uses.
        dst.execute("PRAGMA journal_mode=DELETE")
    try:
        _check_sqlite_copy(partial)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    os.replace(partial, out)
    revision, rows = _counts(f"sqlite:///{out}")
    return BackupReport("sqlite", out, out.stat().st_size, revision, rows)


@contextlib.contextmanager
def _no_serve_running(data_dir: Path) -> Iterator[None]:
    lock_path = data_dir / "serve.lock"
    if not lock_path.exists():
        yield None
        return
    with lock_path.open("a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BackupError(
                f"{data_dir}: `drivebench serve` is running on this folder; stop it before restoring"
            ) from None
        try:
            yield None
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def restore_sqlite(backup: Path, url: str, *, force: bool) -> BackupReport:
    target = _sqlite_path(url)
    _check_sqlite_copy(backup)
    target.parent.mkdir(parents=True, exist_ok=True)
    with _no_serve_running(target.parent):
        if target.exists() and _has_schema(f"sqlite:///{target}") and not force:
            raise BackupError(
                f"{target} already holds a database; restore into a fresh folder, "
                "or pass --force to replace it"
            )
        partial = target.with_name(target.name + ".restoring")
        partial.unlink(missing_ok=True)
        with (
            contextlib.closing(sqlite3.connect(f"file:{backup}?mode=ro", uri=True)) as src,
            contextlib.closing(sqlite3.connect(partial)) as dst,
        ):
            src.backup(dst, pages=-1)
        _check_sqlite_copy(partial)
        # The old database's WAL and shared-memory files belong to the replaced file: drop them.
        for suffix in ("-wal", "-shm"):
            Path(f"{target}{suffix}").unlink(missing_ok=True)
        os.replace(partial, target)
    revision, rows = _counts(f"sqlite:///{target}")
    return BackupReport("sqlite", backup, backup.stat().st_size, revision, rows)


def postgres_tool(name: str) -> str:
    """`pg_dump` / `pg_restore`: from PATH, else the newest /usr/lib/postgresql/*/bin."""
    found = shutil.which(name)
    if found:
        return found
    candidates = sorted(
        glob.glob(f"/usr/lib/postgresql/*/bin/{name}"), key=lambda p: int(Path(p).parts[-3]), reverse=True
    )
    if not candidates:
        raise BackupError(
            f"{name} not found on PATH or in /usr/lib/postgresql/*/bin: install postgresql-client"
        )
    return candidates[0]


def _run(argv: list[str], what: str) -> None:
    try:
        done = subprocess.run(argv, capture_output=True, text=True, check=False)
    except OSError as exc:
        raise BackupError(f"cannot run {argv[0]}: {exc}") from exc
    if done.returncode != 0:
        last = (done.stderr.strip() or done.stdout.strip() or "no output").splitlines()[-1]
        raise BackupError(f"{what} failed (exit {done.returncode}): {last}")


def backup_postgres(url: str, out: Path) -> BackupReport:
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    partial.unlink(missing_ok=True)
    argv = [
        postgres_tool("pg_dump"),
        "--format=custom",
        "--no-owner",
        "--file",
        str(partial),
        _libpq_url(url),
    ]
    try:
        _run(argv, "pg_dump")
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    os.replace(partial, out)
    revision, rows = _counts(url)
    return BackupReport("postgresql", out, out.stat().st_size, revision, rows)


def restore_postgres(backup: Path, url: str, *, force: bool) -> BackupReport:
    if _has_schema(url) and not force:
        raise BackupError(
            f"{make_url(url).database}: the database already holds tables; restore into an empty database "
            "(createdb), or pass --force to drop and replace them"
        )
    argv = [postgres_tool("pg_restore"), "--no-owner", "--single-transaction", "--exit-on-error"]
    if force:
        argv += ["--clean", "--if-exists"]
    _run([*argv, "--dbname", _libpq_url(url), str(backup)], "pg_restore")
    revision, rows = _counts(url)
    return BackupReport("postgresql", backup, backup.stat().st_size, revision, rows)


def _kind(path: Path) -> str:
    try:
        with path.open("rb") as handle:
            head = handle.read(16)
    except OSError as exc:
        raise BackupError(f"{path}: cannot read the backup: {exc.strerror}") from exc
    if head.startswith(SQLITE_MAGIC):
        return "sqlite"
    if head.startswith(PGDUMP_MAGIC):
        return "postgresql"
    raise BackupError(f"{path}: neither a SQLite database nor a pg_dump custom-format archive")


def backup(url: str, out: Path) -> BackupReport:
    """Back up the database at `url` into the file `out` (see the module docstring)."""
    if make_url(url).get_backend_name() == "sqlite":
        return backup_sqlite(url, out)
    return backup_postgres(url, out)


def restore(backup_file: Path, url: str, *, force: bool = False) -> BackupReport:
    """Restore `backup_file` into the database at `url` (of the same backend as the backup)."""
    kind = _kind(backup_file)
    backend = "sqlite" if make_url(url).get_backend_name() == "sqlite" else "postgresql"
    if kind != backend:
        raise BackupError(
            f"{backup_file} is a {kind} backup but the target is a {backend} database; "
            "restore it into the same kind of database it came from"
        )
    if kind == "sqlite":
        return restore_sqlite(backup_file, url, force=force)
    return restore_postgres(backup_file, url, force=force)
