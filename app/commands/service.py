"""Service administration: `db upgrade`, `user create`, `token create`, `rescore`, `dataset load`.

Every command reads its configuration from the environment (`DATABASE_URL`, `BROKER_URL`, ...;
see `app.core.settings`) and runs in one committed unit of work. Tasks (re-scoring) are sent only
after the commit. `--data-dir DIR` (default `./drivebench-data`, the data directory of
`drivebench serve`) points every one of them at the database and broker of that directory,
overriding DATA_DIR, DATABASE_URL and BROKER_URL. A command that needs the tables and finds no
migrated database says so in one line, naming the command that creates it.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.core.datadir import DEFAULT_DATA_DIR

if TYPE_CHECKING:
    from app.core.db import Database
    from app.core.settings import Settings

from app.commands.backup import add_backup_commands

# SQLAlchemy, Celery and the settings are imported inside the handlers: every `drivebench` command
# builds the whole parser, and `drivebench evaluate` must not pay ~0.4 s to import them.


def settings_for(args: argparse.Namespace) -> Settings:
    """The environment's settings, or with `--data-dir` those of that data directory."""
    from app.core.settings import Settings, get_settings

    if getattr(args, "data_dir", None) is None:
        return get_settings()
    # init values win over the environment; empty URLs are derived from the data dir
    return Settings(data_dir=Path(args.data_dir).resolve(), database_url="", broker_url="")


def _data_dir_flag(args: argparse.Namespace) -> str:
    return f" --data-dir {args.data_dir}" if getattr(args, "data_dir", None) is not None else ""


def open_migrated_database(settings: Settings, args: argparse.Namespace) -> Database:
    """The database of `settings`, or a `UserError` naming the command that creates it when it does
    not exist or was never migrated (instead of `no such table` deep inside a command)."""
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import SQLAlchemyError

    from app.core import migrations
    from app.core.db import Database
    from app.core.errors import UserError

    url = make_url(settings.database_url)
    where = url.database if settings.is_sqlite else url.render_as_string(hide_password=True)
    create = (
        f"create it with `drivebench db upgrade{_data_dir_flag(args)}` "
        f"(or start `drivebench serve{_data_dir_flag(args)}`, which also loads the demo benchmark)"
    )
    if settings.is_sqlite and url.database not in (None, "", ":memory:") and not Path(url.database).is_file():
        raise UserError(f"no database at {where}: {create}")
    database = Database.from_settings(settings)
    try:
        with database.engine.connect() as conn:
            revision = migrations.current_revision(conn)
    except SQLAlchemyError as exc:
        database.dispose()
        reason = str(getattr(exc, "orig", None) or exc).splitlines()[0]
        raise UserError(f"cannot open the database at {where}: {reason}") from None
    if revision is None:
        database.dispose()
        raise UserError(f"the database at {where} has no tables (not migrated): {create}")
    return database


def run_db_upgrade(args: argparse.Namespace) -> int:
    from app.core import migrations
    from app.core.db import Database

    settings = settings_for(args)
    if settings.is_sqlite:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
    migrations.upgrade(settings.database_url, args.revision)
    database = Database.from_settings(settings)
    try:
        with database.engine.connect() as conn:
            print(f"database at revision {migrations.current_revision(conn)}")
    finally:
        database.dispose()
    return 0


def run_user_create(args: argparse.Namespace) -> int:
    from app.accounts.service import create_user

    database = open_migrated_database(settings_for(args), args)
    try:
        with database.session(write=True) as db:
            user = create_user(db, args.name, args.email, args.password, admin=args.admin)
            role = user.role
    finally:
        database.dispose()
    print(f"created {role} {args.name} <{args.email}>")
    return 0


def run_token_create(args: argparse.Namespace) -> int:
    from app.accounts.service import create_token, get_user_by_name

    settings = settings_for(args)
    database = open_migrated_database(settings, args)
    try:
        with database.session(write=True) as db:
            user = get_user_by_name(db, args.name)
            days = (
                None
                if args.never_expires
                else (args.days if args.days is not None else settings.token_lifetime_days)
            )
            created = create_token(db, user, args.token_name, lifetime_days=days)
            expires = created.token.expires_at
    finally:
        database.dispose()
    until = f"expires {expires:%Y-%m-%d}" if expires is not None else "never expires"
    print(f"API token {args.token_name!r} for {args.name} ({until}); shown only now:")
    print(created.plaintext)
    return 0


def run_rescore(args: argparse.Namespace) -> int:
    from app.core.queue import TaskBuffer, TaskQueue
    from app.submissions.service import request_rescore

    if not args.all and not args.track:
        raise _usage("rescore: give --track T or --all")
    settings = settings_for(args)
    database = open_migrated_database(settings, args)
    tasks = TaskBuffer()
    try:
        with database.session(write=True) as db:
            ids = request_rescore(db, tasks, track=None if args.all else args.track, force=args.force)
    except BaseException:
        tasks.discard()
        raise
    finally:
        database.dispose()
    queue = TaskQueue(settings.broker_url)
    try:
        sent = tasks.flush(queue)
    finally:
        queue.close()
    print(f"queued {len(ids)} submission(s) for re-scoring; {sent} task(s) sent")
    return 0


def run_dataset_load(args: argparse.Namespace) -> int:
    from app.benchmarks.folder import read_benchmark
    from app.benchmarks.service import load_benchmark
    from app.submissions.standings import ensure_current

    folder = read_benchmark(args.bench)
    database = open_migrated_database(settings_for(args), args)
    try:
        with database.session(write=True) as db:
            report = load_benchmark(db, folder)
            # A new ground-truth version changes which results each entry is ranked on.
            ensure_current(db)
    finally:
        database.dispose()
    print(report.summary())
    return 0


def add_dataset_load(sub: Any) -> None:
    """The `dataset load BENCH` sub-command (registered by `app.commands.dataset`)."""
    parser: argparse.ArgumentParser = sub.add_parser(
        "load",
        help="put a benchmark folder into the database (new ground-truth version when it changed)",
        description="Load BENCH (the host's full folder, with hidden ground truth) into DATABASE_URL.",
    )
    parser.add_argument("bench", type=Path, metavar="BENCH", help="benchmark folder with benchmark.yaml")
    add_data_dir(parser)
    parser.set_defaults(handler=run_dataset_load)


def add_data_dir(parser: argparse.ArgumentParser) -> None:
    """`--data-dir DIR`: the data directory whose database (and broker) the command uses."""
    parser.add_argument(
        "--data-dir",
        type=Path,
        default=None,
        metavar="DIR",
        help=f"data directory of `drivebench serve` (default ./{DEFAULT_DATA_DIR}, or DATA_DIR / "
        "DATABASE_URL from the environment)",
    )


def _positive_days(text: str) -> int:
    try:
        days = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of days, got {text!r}") from None
    if not 1 <= days <= 36_500:
        raise argparse.ArgumentTypeError(f"a token lives 1 to 36500 days, not {days}")
    return days


def _usage(message: str) -> Exception:
    from app.core.errors import UserError

    return UserError(message)


def register(subparsers: Any) -> None:
    db = subparsers.add_parser("db", help="database schema (Alembic migrations)")
    db_sub = db.add_subparsers(dest="db_command", metavar="SUBCOMMAND", required=True)
    upgrade = db_sub.add_parser("upgrade", help="apply the migrations to DATABASE_URL")
    upgrade.add_argument("--revision", default="head", help="target revision (default: head)")
    add_data_dir(upgrade)
    upgrade.set_defaults(handler=run_db_upgrade)
    add_backup_commands(db_sub)

    user = subparsers.add_parser("user", help="accounts")
    user_sub = user.add_subparsers(dest="user_command", metavar="SUBCOMMAND", required=True)
    create = user_sub.add_parser("create", help="create an account")
    create.add_argument("name", metavar="NAME")
    create.add_argument("--email", required=True)
    create.add_argument("--password", required=True)
    create.add_argument("--admin", action="store_true", help="role admin (moderation, baselines, no quota)")
    add_data_dir(create)
    create.set_defaults(handler=run_user_create)

    token = subparsers.add_parser("token", help="API tokens")
    token_sub = token.add_subparsers(dest="token_command", metavar="SUBCOMMAND", required=True)
    token_create = token_sub.add_parser("create", help="print a new API token for user NAME (shown once)")
    token_create.add_argument("name", metavar="NAME", help="the user")
    token_create.add_argument("--token-name", default="cli", help="label of the token (default: cli)")
    token_create.add_argument(
        "--days", type=_positive_days, default=None, help="lifetime in days (default: TOKEN_LIFETIME_DAYS)"
    )
    token_create.add_argument("--never-expires", action="store_true")
    add_data_dir(token_create)
    token_create.set_defaults(handler=run_token_create)

    rescore = subparsers.add_parser(
        "rescore",
        help="re-score entries lacking results for the current ground truth and scorer versions",
        description=(
            "Queue scored submissions that have no results for the current ground-truth and scorer "
            "versions, and failed ones (system faults), for scoring again. Rejected, cancelled and "
            "withdrawn submissions are never re-queued. Old results are kept: the leaderboard ranks "
            "an entry on them, with their versions, until the new results land. Re-scoring never "
            "counts against a user's quota."
        ),
    )
    which = rescore.add_mutually_exclusive_group()
    which.add_argument("--track", metavar="T", help="only this track")
    which.add_argument("--all", action="store_true", help="every track")
    rescore.add_argument(
        "--force", action="store_true", help="re-score every scored entry, also those that are current"
    )
    add_data_dir(rescore)
    rescore.set_defaults(handler=run_rescore)
