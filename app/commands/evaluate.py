"""`drivebench evaluate` and `drivebench evaluate-dir` (owned by the scorer work, issue 2)."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser("evaluate", help="score a trajectory locally")
    parser.set_defaults(handler=lambda args: 0)
