"""Real `drivebench worker` processes answer Celery's ping on both brokers, so health can count them."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from app.core.settings import Settings
from tests.e2e.procs import Proc, wait_for, worker_argv, worker_ready
from worker.celery_app import create_celery_app

pytestmark = pytest.mark.services


def _start_workers(env: dict[str, str], log_dir: Path, nodes: list[str]) -> list[Proc]:
    workers = [Proc(node.split("@")[0], worker_argv(node), env, log_dir) for node in nodes]
    for proc in workers:
        wait_for(lambda proc=proc: worker_ready(proc), timeout_s=60, what=f"{proc.name} ready")
    return workers


def _ping_nodes(settings: Settings, expected: int) -> set[str]:
    celery = create_celery_app(settings)
    try:

        def names() -> set[str] | None:
            replies = celery.control.ping(timeout=1.5)
            found = {name for reply in replies for name in reply}
            return found if len(found) == expected else None

        return wait_for(names, timeout_s=30, what=f"{expected} workers answering ping")
    finally:
        celery.close()


def test_two_embedded_workers_answer_ping_over_the_filesystem_transport(tmp_path: Path) -> None:
    broker = f"filesystem://localhost{tmp_path}/broker"
    env = {**os.environ, "DATA_DIR": str(tmp_path), "BROKER_URL": broker}
    workers = _start_workers(env, tmp_path / "logs", ["fs1@test", "fs2@test"])
    try:
        settings = Settings(data_dir=tmp_path, broker_url=broker)
        assert _ping_nodes(settings, 2) == {"fs1@test", "fs2@test"}
    finally:
        for proc in workers:
            proc.stop()
    assert all(proc.popen.returncode is not None for proc in workers)


def test_two_workers_answer_ping_over_redis(tmp_path: Path, redis_broker: str) -> None:
    env = {**os.environ, "DATA_DIR": str(tmp_path), "BROKER_URL": redis_broker}
    workers = _start_workers(env, tmp_path / "logs", ["r1@test", "r2@test"])
    try:
        assert _ping_nodes(Settings(data_dir=tmp_path, broker_url=redis_broker), 2) == {"r1@test", "r2@test"}
    finally:
        for proc in workers:
            proc.stop()
