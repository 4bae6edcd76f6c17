"""Fixtures of the end-to-end tests: a uniquely named PostgreSQL database, a private Redis database."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from urllib.parse import urlsplit

import psycopg
import pytest

from tests.e2e.procs import private_redis_db


@pytest.fixture
def pg_url(postgres_admin_url: str) -> Iterator[str]:
    """A fresh, empty PostgreSQL database (uniquely named, dropped afterwards)."""
    name = f"drivebench_e2e_{uuid.uuid4().hex[:16]}"
    with psycopg.connect(postgres_admin_url, autocommit=True) as conn:
        conn.execute(f"CREATE DATABASE {name}")  # type: ignore[arg-type]
    try:
        yield urlsplit(postgres_admin_url)._replace(path=f"/{name}").geturl()
    finally:
        with psycopg.connect(postgres_admin_url, autocommit=True) as conn:
            conn.execute(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")  # type: ignore[arg-type]


@pytest.fixture
def redis_broker(redis_url: str) -> Iterator[str]:
    """A Redis database no parallel run shares (claimed, flushed afterwards)."""
    with private_redis_db(redis_url) as url:
        yield url
