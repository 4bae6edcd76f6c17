"""Shared fixtures: real PostgreSQL, SQLite and Redis; a fresh migrated database for every test.

DB-backed tests take the `db_url` fixture (or `database`, `db`), parametrised over SQLite and
PostgreSQL. The schema is built once per backend by the Alembic migrations (a template: a SQLite
file, a PostgreSQL `TEMPLATE` database); each test gets its own copy, so tests are isolated and may
commit, run threads and open several connections.

Servers: PostgreSQL at TEST_POSTGRES_URL (default postgresql://postgres@127.0.0.1:5432/postgres,
a maintenance database of a superuser) and Redis at TEST_REDIS_URL (default redis://127.0.0.1:6379;
each test that needs a broker claims an empty database of its own, `broker_url`).
When one is unreachable: with CI=true the run FAILS, saying what to start; locally a throwaway
server is started in a temp dir if its binaries exist (initdb/pg_ctl, redis-server), else it fails.
Nothing is ever skipped.
"""

from __future__ import annotations

import glob
import itertools
import os
import shutil
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest
from sqlalchemy.orm import Session

from app.core import migrations
from app.core.db import Database
from app.core.settings import Settings

DEFAULT_PG_URL = "postgresql://postgres@127.0.0.1:5432/postgres"
DEFAULT_REDIS_URL = "redis://127.0.0.1:6379/0"
PG_HINT = (
    "start it with `pg_ctlcluster 15 main start` (Debian) or `docker run -p 5432:5432 "
    "-e POSTGRES_HOST_AUTH_METHOD=trust postgres:15`, or set TEST_POSTGRES_URL to a superuser URL"
)
REDIS_HINT = (
    "start it with `redis-server --port 6379 --daemonize yes` or `docker run -p 6379:6379 redis:7`, "
    "or set TEST_REDIS_URL"
)
BACKENDS = ("sqlite", "postgresql")


def _in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def _port_open(host: str, port: int, timeout_s: float = 1.0) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def _pg_reachable(url: str) -> bool:
    import psycopg

    try:
        with psycopg.connect(url, connect_timeout=3):
            return True
    except psycopg.Error:
        return False


def _start_throwaway_postgres(tmp: Path) -> tuple[str, list[str]]:
    """initdb + pg_ctl in `tmp`; returns (admin URL, stop command). Raises RuntimeError if impossible."""
    bins = sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True)
    bindir = next((Path(b) for b in bins if (Path(b) / "initdb").exists()), None)
    if bindir is None and shutil.which("initdb"):
        bindir = Path(shutil.which("initdb") or "").parent
    if bindir is None:
        raise RuntimeError("no initdb found")
    datadir = tmp / "pgdata"
    port = _free_port()
    prefix: list[str] = []
    if os.geteuid() == 0:  # initdb refuses to run as root
        prefix = ["runuser", "-u", "postgres", "--"]
        shutil.chown(tmp, "postgres")
    subprocess.run(
        [*prefix, str(bindir / "initdb"), "-D", str(datadir), "-U", "postgres", "--auth=trust", "-E", "UTF8"],
        check=True,
        capture_output=True,
    )
    opts = f"-p {port} -k {tmp} -c listen_addresses=127.0.0.1 -c fsync=off"
    subprocess.run(
        [
            *prefix,
            str(bindir / "pg_ctl"),
            "-D",
            str(datadir),
            "-o",
            opts,
            "-w",
            "-l",
            str(tmp / "pg.log"),
            "start",
        ],
        check=True,
        capture_output=True,
    )
    stop = [*prefix, str(bindir / "pg_ctl"), "-D", str(datadir), "-m", "fast", "stop"]
    return f"postgresql://postgres@127.0.0.1:{port}/postgres", stop


@pytest.fixture(scope="session")
def postgres_admin_url() -> Iterator[str]:
    """URL of a PostgreSQL maintenance database on which the tests may CREATE/DROP DATABASE."""
    url = os.environ.get("TEST_POSTGRES_URL", DEFAULT_PG_URL)
    if _pg_reachable(url):
        yield url
        return
    if _in_ci():
        pytest.fail(
            f"PostgreSQL is not reachable at {url} (CI=true, so this fails): {PG_HINT}", pytrace=False
        )
    tmp = Path(tempfile.mkdtemp(prefix="drivebench-pg-"))
    try:
        url, stop = _start_throwaway_postgres(tmp)
    except (RuntimeError, OSError, subprocess.CalledProcessError) as exc:
        pytest.fail(f"PostgreSQL is not reachable at {url} and no throwaway server ({exc}): {PG_HINT}")
    try:
        yield url
    finally:
        subprocess.run(stop, check=False, capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)


@pytest.fixture(scope="session")
def redis_url() -> Iterator[str]:
    """The Redis server's URL; tests take a database of their own from it (`broker_url`)."""
    url = os.environ.get("TEST_REDIS_URL", DEFAULT_REDIS_URL)
    parts = urlsplit(url)
    if _port_open(parts.hostname or "127.0.0.1", parts.port or 6379):
        yield url
        return
    if _in_ci():
        pytest.fail(f"Redis is not reachable at {url} (CI=true, so this fails): {REDIS_HINT}", pytrace=False)
    server = shutil.which("redis-server")
    if server is None:
        pytest.fail(f"Redis is not reachable at {url} and redis-server is not installed: {REDIS_HINT}")
    port = _free_port()
    proc = subprocess.Popen(
        [server, "--port", str(port), "--bind", "127.0.0.1", "--save", "", "--appendonly", "no"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 10
    while not _port_open("127.0.0.1", port, 0.2):
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"throwaway redis-server did not start on port {port}: {REDIS_HINT}")
        time.sleep(0.05)
    try:
        yield f"redis://127.0.0.1:{port}/0"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def _pg_url(admin_url: str, database: str) -> str:
    parts = urlsplit(admin_url)
    return parts._replace(path=f"/{database}").geturl()


def _pg_admin(admin_url: str, *statements: str) -> None:
    import psycopg

    with psycopg.connect(admin_url, autocommit=True) as conn:
        for statement in statements:
            conn.execute(statement)  # type: ignore[arg-type]


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("sqlite-template") / "template.db"
    migrations.upgrade(f"sqlite:///{path}")
    return path


@pytest.fixture(scope="session")
def postgres_template(postgres_admin_url: str) -> Iterator[str]:
    name = f"drivebench_test_template_{os.getpid()}"
    _pg_admin(postgres_admin_url, f"DROP DATABASE IF EXISTS {name} WITH (FORCE)", f"CREATE DATABASE {name}")
    migrations.upgrade(_pg_url(postgres_admin_url, name))
    yield name
    _pg_admin(postgres_admin_url, f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")


_counter = itertools.count()


@pytest.fixture(params=BACKENDS)
def db_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """URL of a fresh database with the migrated schema, on SQLite and on PostgreSQL."""
    if request.param == "sqlite":
        template: Path = request.getfixturevalue("sqlite_template")
        path = tmp_path / "test.db"
        shutil.copyfile(template, path)
        yield f"sqlite:///{path}"
        return
    admin: str = request.getfixturevalue("postgres_admin_url")
    template_name: str = request.getfixturevalue("postgres_template")
    name = f"drivebench_test_{os.getpid()}_{next(_counter)}"
    _pg_admin(admin, f"CREATE DATABASE {name} TEMPLATE {template_name}")
    try:
        yield _pg_url(admin, name)
    finally:
        _pg_admin(admin, f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")


@pytest.fixture
def database(db_url: str) -> Iterator[Database]:
    database = Database(db_url)
    yield database
    database.dispose()


@pytest.fixture
def db(database: Database) -> Iterator[Session]:
    """A plain session on the test's database; the test decides when to commit."""
    session = database.session_factory()
    try:
        yield session
    finally:
        session.rollback()
        session.close()


# ---- the API -------------------------------------------------------------------------------------

TEST_SECRET = "test-secret-key-that-is-long-enough-0123456789"


REDIS_OWNER_KEY = "drivebench-test-owner"  # the same claim key as tests/e2e/procs.private_redis_db


@pytest.fixture
def broker_url(redis_url: str) -> Iterator[str]:
    """A Redis database of its own for this test: the first empty one among 1..14, claimed with an
    owner key (SET NX, expiring) so that parallel runs and the worker tests never share a queue;
    flushed afterwards."""
    import uuid

    import redis

    parts = urlsplit(redis_url)
    owner = uuid.uuid4().hex
    for number in range(1, 15):
        client = redis.Redis(host=parts.hostname or "127.0.0.1", port=parts.port or 6379, db=number)
        try:
            if client.dbsize() == 0 and client.set(REDIS_OWNER_KEY, owner, nx=True, ex=900):
                try:
                    yield parts._replace(path=f"/{number}").geturl()
                finally:
                    if client.get(REDIS_OWNER_KEY) == owner.encode():
                        client.flushdb()
                return
        finally:
            client.close()
    pytest.fail(f"no free Redis database among 1..14 on {redis_url}")


@pytest.fixture
def api_settings(db_url: str, broker_url: str, tmp_path: Path) -> Settings:
    """Settings of a test API: the test's database and its own Redis database as the broker."""
    return Settings(
        environment="test",
        secret_key=TEST_SECRET,
        data_dir=tmp_path / "data",
        database_url=db_url,
        broker_url=broker_url,
        # Tests read a board right after changing it; the micro-cache has a test of its own.
        public_cache_s=0.0,
    )


@pytest.fixture
def broker(broker_url: str) -> Iterator[Any]:
    """A Redis client on the test's broker database (see `queued_tasks` in tests/service_helpers)."""
    import redis

    client = redis.Redis.from_url(broker_url)
    yield client
    client.close()


@pytest.fixture
def client(api_settings: Settings, broker: Any) -> Iterator[Any]:
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(create_app(api_settings), raise_server_exceptions=False) as test_client:
        yield test_client


@pytest.fixture
def tiny(db: Session, tmp_path: Path) -> Session:
    """`db` with the tiny benchmark loaded (tests.service_helpers.write_tiny_benchmark)."""
    from tests.service_helpers import load_tiny

    load_tiny(db, tmp_path / "bench")
    return db
