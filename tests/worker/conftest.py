"""Fixtures of the worker tests: a prepared PostgreSQL database and a private Redis broker per module."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

import psycopg
import pytest

from tests.e2e.conftest import pg_url, redis_broker  # noqa: F401 - re-exported fixtures
from tests.e2e.procs import private_redis_db
from tests.e2e.stack import prepare_database


@dataclass(frozen=True)
class PreparedService:
    database_url: str
    broker_url: str
    token: str
    root: Path


@pytest.fixture(scope="module")
def prepared(
    postgres_admin_url: str, redis_url: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[PreparedService]:
    """Tiny benchmark loaded into a fresh PostgreSQL database (user alice), plus a private Redis db."""
    name = f"drivebench_worker_{uuid.uuid4().hex[:16]}"
    with psycopg.connect(postgres_admin_url, autocommit=True) as conn:
        conn.execute(f"CREATE DATABASE {name}")  # type: ignore[arg-type]
    url = urlsplit(postgres_admin_url)._replace(path=f"/{name}").geturl()
    root = tmp_path_factory.mktemp("worker")
    try:
        token = prepare_database(url, root / "bench")
        with private_redis_db(redis_url) as broker:
            yield PreparedService(database_url=url, broker_url=broker, token=token, root=root)
    finally:
        with psycopg.connect(postgres_admin_url, autocommit=True) as conn:
            conn.execute(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")  # type: ignore[arg-type]
