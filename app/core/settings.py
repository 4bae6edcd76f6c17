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

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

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
    data_dir: Path = Field(default=Path("data"), description="embedded default: SQLite file and broker here")
    database_url: str = Field(
        default="", description="SQLAlchemy URL; default sqlite:///DATA_DIR/drivebench.db"
    )
    broker_url: str = Field(
        default="",
        description="Celery broker URL; default kombu's filesystem transport in DATA_DIR/broker",
    )
    secret_key: str = DEFAULT_SECRET_KEY
    sql_echo: bool = False

    # Uploads (DESIGN §6). Sizes in bytes.
    max_upload_bytes: int = Field(default=64 * 1024 * 1024, gt=0)
    max_archive_files: int = Field(default=512, gt=0)
    max_uncompressed_bytes: int = Field(default=512 * 1024 * 1024, gt=0)
    max_compression_ratio: float = Field(default=200.0, gt=1.0)

    # Scoring lifecycle: lease a worker holds on a running submission, how long a queued submission
    # may wait unclaimed before the sweeper re-sends its task, and how many claims before `failed`.
    lease_s: float = Field(default=900.0, gt=0)
    queued_resend_s: float = Field(default=300.0, gt=0)
    max_attempts: int = Field(default=3, ge=1)

    # Accounts.
    token_lifetime_days: int = Field(default=365, ge=1)
    anonymous_expiry_days: int = Field(default=90, ge=1)
    registration_open: bool = Field(default=True, description="/account/register accepts sign-ups")
    session_lifetime_days: int = Field(default=14, ge=1, description="a web login lasts this long")

    # Health check: how long to wait for Celery workers to answer a ping, in seconds.
    worker_ping_timeout_s: float = Field(default=1.0, gt=0)

    @model_validator(mode="after")
    def _defaults_and_secret(self) -> Settings:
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
    def is_sqlite(self) -> bool:
        return self.database_url.startswith("sqlite")


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The process's settings, read from the environment on first use (call `cache_clear()` to re-read)."""
    return Settings()
