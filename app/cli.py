"""The `drivebench` command: one parser, with each command group defined beside the code it drives.

Every command module under `app.commands` exposes `register(subparsers)`; it adds its sub-commands
and sets `handler` on each, a function `(argparse.Namespace) -> int` returning the exit code.
Bad input raises a `UserError` (or a `ScoringError`), which becomes one `error:` line and exit 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from app.commands import COMMAND_MODULES
from app.core.errors import EXIT_BAD_INPUT, UserError
from app.scoring.errors import ScoringError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drivebench",
        description="Segway DRIVE benchmark: local evaluation, dataset tools and the leaderboard service.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMAND_MODULES:
        module.register(subparsers)
    return parser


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
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
