"""The one default data directory, in a stdlib-only module so that building the CLI parser (which
shows it in `--help`) imports no settings machinery."""

from __future__ import annotations

from pathlib import Path

DEFAULT_DATA_DIR = Path("drivebench-data")
"""The data directory (SQLite database, broker, logs, secret key) of `drivebench serve` and the
default of every command that touches the database, relative to the working directory."""
