"""The service's configuration: one typed `Settings`, read from the environment once.

Every process (API, worker, sweeper, CLI) reads its configuration through `get_settings()`; nothing
reads `os.environ` elsewhere. Production hosts are configured only by environment variables
(`DATABASE_URL`, `BROKER_URL`, `SECRET_KEY`, ...); the embedded default keeps everything under
`DATA_DIR`. A default or short `SECRET_KEY` is refused unless `ENVIRONMENT=development` (the default).
"""

from __future__ import annotations

from enum import StrEnum
from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from app.core.datadir import DEFAULT_DATA_DIR

DEFAULT_SECRET_KEY = "insecure-development-key-change-me"
MIN_SECRET_KEY_CHARS = 32


class Environment(StrEnum):
    DEVELOPMENT = "development"
    TEST = "test"
    PRODUCTION = "production"


class Settings(BaseSettings):
    """Configuration of one process. Field names are the environment variable names (case-insensitive)."""

    model_config = SettingsConfigDict(env_prefix="", case_sensitive=False, extra="ignore")

    environment: Environment = Environment.DEVELOPMENT
    data_dir: Path = Field(
        default=DEFAULT_DATA_DIR, description="embedded default: SQLite file and broker here"
    )
    database_url: str = Field(
        default="", description="SQLAlchemy URL; default sqlite:///DATA_DIR/drivebench.db"
    )
    broker_url: str = Field(
        default="",
        description="Celery broker URL; default kombu's filesystem transport in DATA_DIR/broker",
    )
    secret_key: str = DEFAULT_SECRET_KEY
    sql_echo: bool = False

    # Database connections of one process, and so how many of the API's requests use the database
    # at once (the others wait, holding neither a thread nor a connection, up to `db_wait_s`, then
    # get 503 with Retry-After). PostgreSQL's max_connections must cover every API process's pool
    # plus the workers' (docs/operations.md).
    db_pool_size: int = Field(default=8, ge=1, le=64)
    db_wait_s: float = Field(default=15.0, gt=0)
    # How long an API process reuses the rendered page of a public board for anonymous readers
    # (a micro-cache: under load one render per page per interval, the rest from memory); 0 turns
    # it off. 5 s, not 1 s: each re-render of a 10 000-entry board stalls its process's other
    # requests while it holds the GIL, which at 1 s was the read path's p99 (bench_read.py: first
    # page p99 136-322 ms at 1 s, 21-33 ms at 5 s, same load). Anonymous responses say `max-age=10`
    # anyway, so readers may see a board up to that old whatever this is; a logged-in reader and
    # this process's own writes always see fresh numbers.
    public_cache_s: float = Field(default=5.0, ge=0, le=60)

    # Uploads (DESIGN §6). Sizes in bytes.
    max_upload_bytes: int = Field(default=64 * 1024 * 1024, gt=0)
    max_archive_files: int = Field(default=512, gt=0)
    # Archive caps, from the largest real submission: the paper preset's mapping/odometry baselines
    # are 21.4 MB zips holding 45 files, 49.4 MB in all, the largest file 11.7 MB (a 2 h session at
    # 10 Hz). 64 MiB per file is 5.7x that (a 2 h session at ~55 Hz); 128 MiB in all is 2.7x the
    # largest archive. A worker parsing an archive at the caps stays well under 1 GiB.
    max_member_bytes: int = Field(default=64 * 1024 * 1024, gt=0)
    max_uncompressed_bytes: int = Field(default=128 * 1024 * 1024, gt=0)
    max_compression_ratio: float = Field(default=200.0, gt=1.0)

    # A worker pool process whose resident memory passed this after a task is replaced by a fresh
    # one (Celery's worker_max_memory_per_child). Scoring an archive at the caps above takes a
    # worker to well under this; see bench/bench_limits.py.
    worker_max_memory_mib: int = Field(default=1024, gt=0)

    # Scoring lifecycle: the lease a worker holds on a running submission, renewed every
    # `lease_heartbeat_s` while it scores (a dead worker's submission is re-queued within about
    # `lease_s` plus a sweeper pass); the task's hard time limit (what a hung task may run at most);
    # how long a queued submission may wait unclaimed before the sweeper re-sends its task (a lost
    # message); and how many claims before `failed`.
    lease_s: float = Field(default=60.0, gt=0)
    lease_heartbeat_s: float = Field(default=15.0, gt=0)
    task_time_limit_s: float = Field(default=600.0, gt=0)
    queued_resend_s: float = Field(default=60.0, gt=0)
    # How many times a worker tries to reach a broker it lost before it gives up and exits; unset:
    # it keeps trying (every 2, 4, ... at most 30 s) for as long as the broker is away. Celery's own
    # default, 100 tries (about 48 minutes), ends a worker in a long Redis outage.
    broker_connection_max_retries: int | None = Field(default=None, ge=1)
    max_attempts: int = Field(default=3, ge=1)

    # How long a SQLite connection waits for another writer's lock before giving up (a request then
    # gets 503 `database_busy` with Retry-After, a CLI command one `error:` line). Writers hold the
    # lock only briefly (scoring computes outside any transaction), so this is rarely reached.
    database_busy_timeout_s: float = Field(default=30.0, gt=0)

    # Accounts.
    token_lifetime_days: int = Field(default=365, ge=1)
    anonymous_expiry_days: int = Field(default=90, ge=1)
    registration_open: bool = Field(default=True, description="/account/register accepts sign-ups")
    session_lifetime_days: int = Field(default=14, ge=1, description="a web login lasts this long")

    # Operations (docs/operations.md). Workers write a heartbeat row every `heartbeat_interval_s`
    # (health counts a worker alive for 3 intervals); logs are one line per event, JSON or text
    # ("" = JSON in production, text otherwise); a worker serves its Prometheus metrics on
    # `worker_metrics_port` (0 = off; the embedded default shares the API's metrics folder instead).
    heartbeat_interval_s: float = Field(default=10.0, gt=0)
    log_format: Literal["json", "text", ""] = ""
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    worker_metrics_port: int = Field(default=0, ge=0, le=65535)

    @field_validator("log_level", mode="before")
    @classmethod
    def _upper_level(cls, value: object) -> object:
        return value.upper() if isinstance(value, str) else value

    @model_validator(mode="after")
    def _defaults_and_secret(self) -> Settings:
        if self.lease_heartbeat_s * 2 > self.lease_s:
            # Two renewals fit in one lease: one slow or failed renewal does not lose it.
            raise ValueError(
                f"LEASE_HEARTBEAT_S ({self.lease_heartbeat_s:g}) must be at most half of LEASE_S "
                f"({self.lease_s:g})"
            )
        if not self.database_url:
            self.database_url = f"sqlite:///{(self.data_dir / 'drivebench.db').resolve()}"
        if not self.broker_url:
            # The filesystem transport, as `serve` uses: it answers Celery pings (health counts workers).
            self.broker_url = f"filesystem://localhost{(self.data_dir / 'broker').resolve()}"
        if self.environment != Environment.DEVELOPMENT and (
            self.secret_key == DEFAULT_SECRET_KEY or len(self.secret_key) < MIN_SECRET_KEY_CHARS
        ):
            raise ValueError(
                f"SECRET_KEY must be a random string of at least {MIN_SECRET_KEY_CHARS} characters when "
                f"ENVIRONMENT={self.environment.value} (make one with "
                "`python -c 'import secrets; print(secrets.token_urlsafe(48))'`)"
            )
        return self

    @property
    def json_logs(self) -> bool:
        if self.log_format:
            return self.log_format == "json"
        return self.environment == Environment.PRODUCTION

    @property
    def is_sqlite(self) -> bool:
        return self.database_url.startswith("sqlite")


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The process's settings, read from the environment on first use (call `cache_clear()` to re-read)."""
    return Settings()
