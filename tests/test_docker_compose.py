"""docker-compose.yml describes the production topology of DESIGN.md §2 and runs real CLI commands.

The file is parsed with yaml (anchors and merge keys resolved as Compose resolves them) and every
application command is parsed by the real `drivebench` argument parser, so a renamed sub-command or
option breaks this test rather than a deployment.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from app.cli import build_parser
from app.commands import server

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = ROOT / "docker-compose.yml"
APP_SERVICES = ("migrate", "api", "worker", "beat")
REQUIRED_ENV = ("DATABASE_URL", "BROKER_URL", "SECRET_KEY", "ENVIRONMENT")


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    loaded: dict[str, Any] = yaml.safe_load(COMPOSE.read_text(encoding="utf-8"))
    return loaded


@pytest.fixture(scope="module")
def services(compose: dict[str, Any]) -> dict[str, dict[str, Any]]:
    found: dict[str, dict[str, Any]] = compose["services"]
    return found


def test_topology_has_postgres_redis_migrate_api_worker_and_beat(services: dict[str, dict[str, Any]]) -> None:
    assert set(services) == {"postgres", "redis", *APP_SERVICES}
    assert services["postgres"]["image"].startswith("postgres:")
    assert services["redis"]["image"].startswith("redis:")


def test_application_services_are_configured_only_by_environment(services: dict[str, dict[str, Any]]) -> None:
    for name in APP_SERVICES:
        service = services[name]
        env = service["environment"]
        assert set(REQUIRED_ENV) <= set(env), name
        assert env["ENVIRONMENT"] == "production"
        assert env["DATABASE_URL"].startswith("postgresql://") and "@postgres:5432/" in env["DATABASE_URL"]
        assert env["BROKER_URL"].startswith("redis://redis:6379/")
        # The secret is never baked in: Compose refuses to start without it.
        assert re.fullmatch(r"\$\{SECRET_KEY:\?[^}]+\}", env["SECRET_KEY"]), env["SECRET_KEY"]
        # No shared disk between hosts: application containers mount nothing.
        assert "volumes" not in service, name


def test_every_application_image_is_built_from_the_repository_dockerfile(
    services: dict[str, dict[str, Any]],
) -> None:
    dockerfile = (ROOT / "Dockerfile").read_text(encoding="utf-8")
    for name in APP_SERVICES:
        assert services[name]["build"] == ".", name
    # The image carries the whole checkout (what `drivebench db upgrade` reads at run time), minus
    # local state and caches.
    assert "COPY . ." in dockerfile and "pip install --no-deps -e ." in dockerfile
    ignored = (ROOT / ".dockerignore").read_text(encoding="utf-8").split()
    for entry in (".venv", ".git", "drivebench-data"):
        assert entry in ignored, entry
    for kept in ("app", "worker", "migrations"):
        assert kept not in ignored, kept


def test_commands_are_real_drivebench_commands(services: dict[str, dict[str, Any]]) -> None:
    parser = build_parser()
    handlers = {}
    for name in APP_SERVICES:
        command = services[name]["command"]
        assert command[0] == "drivebench", name
        args = parser.parse_args(command[1:])
        handlers[name] = args.handler
    assert handlers["api"] is server.run_api
    assert handlers["worker"] is server.run_worker
    assert handlers["beat"] is server.run_sweeper
    assert parser.parse_args(services["beat"]["command"][1:]).beat is True
    assert services["migrate"]["command"][1:3] == ["db", "upgrade"]


def test_worker_is_scalable(services: dict[str, dict[str, Any]]) -> None:
    worker = services["worker"]
    assert "container_name" not in worker
    assert "ports" not in worker
    assert "hostname" not in worker
    # Its Celery node name must then default to celery@<container hostname>, unique per replica.
    args = build_parser().parse_args(worker["command"][1:])
    assert args.hostname is None


def test_start_order_waits_for_healthy_servers_and_finished_migrations(
    services: dict[str, dict[str, Any]],
) -> None:
    assert services["migrate"]["depends_on"] == {"postgres": {"condition": "service_healthy"}}
    assert services["migrate"]["restart"] == "no"
    for name in ("api", "worker", "beat"):
        depends = services[name]["depends_on"]
        assert depends["migrate"] == {"condition": "service_completed_successfully"}, name
        assert depends["redis"] == {"condition": "service_healthy"}, name
    for name in ("postgres", "redis", "api"):
        assert services[name]["healthcheck"]["test"], name
    assert "pg_isready" in " ".join(services["postgres"]["healthcheck"]["test"])
    assert "/api/v1/health" in " ".join(services["api"]["healthcheck"]["test"])


def test_api_publishes_its_port_and_servers_keep_data_in_named_volumes(compose: dict[str, Any]) -> None:
    services = compose["services"]
    assert services["api"]["ports"] == ["${API_PORT:-8000}:8000"]
    assert services["postgres"]["volumes"] == ["pgdata:/var/lib/postgresql/data"]
    assert set(compose["volumes"]) == {"pgdata", "redisdata"}


def test_a_worker_stop_waits_longer_than_the_task_hard_time_limit(
    services: dict[str, dict[str, Any]],
) -> None:
    # Celery's warm shutdown lets the running task finish; a grace period shorter than the hard
    # time limit would kill it and leave the submission to wait for its lease to expire.
    from app.core.settings import Settings
    from worker.celery_app import time_limits_s

    environment = services["worker"].get("environment", {})
    lease_s = Settings().lease_s
    if isinstance(environment, dict) and "LEASE_S" in environment:
        # compose interpolation: "${LEASE_S:-900}" -> its default
        match = re.fullmatch(r"\$\{LEASE_S:-([0-9.]+)\}|([0-9.]+)", str(environment["LEASE_S"]))
        assert match, environment["LEASE_S"]
        lease_s = float(match.group(1) or match.group(2))
    _, hard_s, _ = time_limits_s(Settings(lease_s=lease_s))
    grace = str(services["worker"]["stop_grace_period"])
    assert grace.endswith("s") and float(grace[:-1]) > hard_s


def _healthcheck_url(service: dict[str, Any]) -> tuple[str, float]:
    command = " ".join(service["healthcheck"]["test"])
    match = re.search(r"urlopen\('([^']+)', timeout=([0-9.]+)\)", command)
    assert match, command
    return match[1], float(match[2])


def _seconds(text: str) -> float:
    match = re.fullmatch(r"([0-9.]+)s", text)
    assert match, text
    return float(match[1])


def test_the_api_healthcheck_asks_readiness_with_a_short_timeout(services: dict[str, dict[str, Any]]) -> None:
    url, timeout_s = _healthcheck_url(services["api"])
    assert url == "http://127.0.0.1:8000/api/v1/health/ready"
    # Readiness answers in milliseconds (no worker ping inside the request): a 1 s budget is ample.
    assert timeout_s <= 1.0
    assert _seconds(services["api"]["healthcheck"]["timeout"]) <= 2.0


def test_each_worker_serves_metrics_on_its_port_and_is_checked_there(
    services: dict[str, dict[str, Any]],
) -> None:
    worker = services["worker"]
    port = worker["environment"]["WORKER_METRICS_PORT"]
    url, timeout_s = _healthcheck_url(worker)
    assert url == f"http://127.0.0.1:{port}/metrics"
    assert timeout_s <= 1.0
    # The merged environment keeps every shared variable.
    assert set(REQUIRED_ENV) <= set(worker["environment"])
    assert "ports" not in worker  # still scalable: nothing published on the host
