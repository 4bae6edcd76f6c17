"""What `drivebench serve` was asked for, and what follows from it: the paths in the data
directory, the signing key, the children's environment and command lines.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.core.datadir import DEFAULT_DATA_DIR  # the one default of every command
from app.core.multiproc import fresh_metrics_dir

ADMIN_NAME = "admin"
ADMIN_EMAIL = "admin@localhost"
DEMO_PRESET = "demo"
#: Sweeper pass interval in the embedded default, seconds.
SWEEPER_INTERVAL_S = 5.0


@dataclass(frozen=True)
class EmbeddedConfig:
    """What `drivebench serve` was asked for. `data_dir` is made absolute."""

    host: str = "127.0.0.1"
    port: int = 8000
    data_dir: Path = DEFAULT_DATA_DIR
    workers: int = 1
    python: str = sys.executable

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}"

    @property
    def database_url(self) -> str:
        return f"sqlite:///{self.data_dir / 'drivebench.db'}"

    @property
    def broker_url(self) -> str:
        return f"filesystem://localhost{self.data_dir / 'broker'}"

    @property
    def benchmark_dir(self) -> Path:
        return self.data_dir / "benchmark"

    @property
    def log_dir(self) -> Path:
        return self.data_dir / "logs"


def secret_key(data_dir: Path) -> str:
    """The data directory's signing key, created on first use (readable by the owner only)."""
    path = data_dir / "secret_key"
    if path.is_file():
        key = path.read_text(encoding="utf-8").strip()
        if key:
            return key
    key = secrets.token_urlsafe(48)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as handle:
        handle.write(key + "\n")
    return key


def child_environment(config: EmbeddedConfig, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment of every child: the same variables production sets, pointing into the data dir."""
    env = dict(os.environ if base is None else base)
    env.update(
        {
            "DATA_DIR": str(config.data_dir),
            "DATABASE_URL": config.database_url,
            "BROKER_URL": config.broker_url,
            "SECRET_KEY": secret_key(config.data_dir),
            "PYTHONUNBUFFERED": "1",
            # One metrics folder for all children: the API's /-/metrics shows the workers' too.
            "PROMETHEUS_MULTIPROC_DIR": str(fresh_metrics_dir(config.data_dir / "metrics")),
        }
    )
    env.setdefault("ENVIRONMENT", "development")
    return env


def drivebench_argv(config: EmbeddedConfig, *args: str) -> list[str]:
    """Command line of a `drivebench` sub-command run with this interpreter."""
    return [config.python, "-m", "app.cli", *args]


def api_argv(config: EmbeddedConfig) -> list[str]:
    return drivebench_argv(config, "api", "--host", config.host, "--port", str(config.port))


def worker_argv(config: EmbeddedConfig, index: int) -> list[str]:
    return drivebench_argv(config, "worker", "--concurrency", "1", "--hostname", f"worker{index}@%h")


def sweeper_argv(config: EmbeddedConfig) -> list[str]:
    return drivebench_argv(config, "sweeper", "--interval", f"{SWEEPER_INTERVAL_S:g}")


@contextlib.contextmanager
def open_database(config: EmbeddedConfig) -> Iterator[Any]:
    """The data directory's database, for the steps `serve` runs in its own process."""
    from app.core.db import Database

    database = Database(config.database_url)
    try:
        yield database
    finally:
        database.dispose()
