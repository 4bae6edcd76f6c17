"""`drivebench db backup FILE` and `drivebench db restore FILE` (see `app.operations.backup`).

The database is the one the other `db` commands use (DATABASE_URL, or DATA_DIR's SQLite file), or
the one named by `--data-dir DIR` (the folder `drivebench serve --data-dir DIR` uses) or
`--database-url URL`. Restoring into a `serve` data folder also records that its first-start steps
(demo benchmark, admin account, baselines) are in the database already, so `serve` on the restored
folder starts the service on the restored data and generates nothing.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

SERVE_DATABASE = "drivebench.db"


def _database_url(args: argparse.Namespace) -> str:
    if args.database_url:
        return str(args.database_url)
    if args.data_dir:
        return f"sqlite:///{(Path(args.data_dir) / SERVE_DATABASE).resolve()}"
    from app.core.settings import get_settings

    return get_settings().database_url


def run_db_backup(args: argparse.Namespace) -> int:
    from app.operations.backup import backup

    report = backup(_database_url(args), Path(args.file))
    print(report.summary("backed up"))
    return 0


def run_db_restore(args: argparse.Namespace) -> int:
    from app.operations.backup import restore

    report = restore(Path(args.file), _database_url(args), force=args.force)
    if args.data_dir and not args.database_url:
        from app.embedded import mark_restored

        mark_restored(Path(args.data_dir).resolve())
    print(report.summary("restored"))
    return 0


def _target(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--data-dir", help="a `drivebench serve` data folder (its drivebench.db)")
    where.add_argument(
        "--database-url", help="SQLAlchemy URL (default: DATABASE_URL, or DATA_DIR's SQLite file)"
    )


def add_backup_commands(db_sub: Any) -> None:
    """`db backup` and `db restore` (registered by `app.commands.service` beside `db upgrade`)."""
    backup = db_sub.add_parser(
        "backup",
        help="copy the database into FILE (consistent; safe while the service runs)",
        description="SQLite: the online backup API, one consistent snapshot, safe while `serve` runs. "
        "PostgreSQL: pg_dump --format=custom. FILE appears only once it is whole.",
    )
    backup.add_argument("file", metavar="FILE", help="where to write the backup")
    _target(backup)
    backup.set_defaults(handler=run_db_backup)

    restore = db_sub.add_parser(
        "restore",
        help="restore FILE (from `db backup`) into an empty database",
        description="SQLite: into a fresh file (stop `serve` first). PostgreSQL: pg_restore into an empty "
        "database, in one transaction. Then `drivebench db upgrade` if the code is newer than the backup.",
    )
    restore.add_argument("file", metavar="FILE", help="a backup made by `drivebench db backup`")
    _target(restore)
    restore.add_argument("--force", action="store_true", help="replace a database that already has tables")
    restore.set_defaults(handler=run_db_restore)
