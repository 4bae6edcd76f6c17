"""The `drivebench` command: one parser, with each command group defined beside the code it drives.

Every command module under `app.commands` exposes `register(subparsers)`; it adds its sub-commands
and sets `handler` on each, a function `(argparse.Namespace) -> int` returning the exit code.
Bad input raises a `UserError` (or a `ScoringError`), which becomes one `error:` line and exit 2.
A database that stays locked past the busy timeout, or is unreachable, is one `error:` line and
exit 75 (EX_TEMPFAIL: try again later), never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from app.commands import COMMAND_MODULES
from app.core.errors import EXIT_BAD_INPUT, EXIT_TRY_AGAIN, UserError
from app.scoring.errors import ScoringError


class _Parser(argparse.ArgumentParser):
    """argparse with DESIGN §9's error contract: one `error:` line naming the command, exit 2.

    Sub-command parsers are built with the same class (argparse's default for `add_subparsers`)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="drivebench",
        description="Segway DRIVE benchmark: local evaluation, dataset tools and the leaderboard service.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMAND_MODULES:
        module.register(subparsers)
    return parser


def _database_fault(exc: Exception) -> str | None:
    """The `error:` text for a database that is busy or unreachable, else None (a bug: re-raised)."""
    if "sqlalchemy" not in sys.modules:  # commands that never touch the database stay light
        return None
    from sqlalchemy.exc import DisconnectionError, OperationalError
    from sqlalchemy.exc import TimeoutError as PoolTimeout

    from app.core.db import is_database_busy

    if is_database_busy(exc):
        return (
            "the database is busy with another write and stayed locked past the busy timeout "
            "(DATABASE_BUSY_TIMEOUT_S); nothing was changed, run the command again"
        )
    if isinstance(exc, OperationalError | DisconnectionError | PoolTimeout):
        reason = str(getattr(exc, "orig", None) or exc).strip().splitlines()[0]
        return f"the database is unreachable ({reason}); nothing was changed"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args.handler(args)
    except (UserError, ScoringError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # The reader went away (`drivebench evaluate ... | head`): not an error of ours. Point stdout
        # at /dev/null so the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:
        message = _database_fault(exc)
        if message is None:
            raise
        print(f"error: {message}", file=sys.stderr)
        return EXIT_TRY_AGAIN
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
