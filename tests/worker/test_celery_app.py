"""The Celery configuration and the retry classification, on real exceptions from real clients."""

from __future__ import annotations

import os
import random
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import redis
import sqlalchemy.exc
from sqlalchemy import create_engine, text

from app.core.settings import Settings
from app.scoring.errors import InvalidTrajectoryFile
from worker.celery_app import broker_transport_options, celery_config, create_celery_app, time_limits_s
from worker.tasks import (
    MAX_TRANSIENT_RETRIES,
    RETRY_CAP_S,
    SCORE_TASK,
    SWEEP_TASK,
    is_transient,
    retry_countdown_s,
)

ROOT = Path(__file__).resolve().parents[2]


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
    return port  # nothing listens on it once the socket is closed


def _settings(tmp_path: Path, **overrides: object) -> Settings:
    values: dict[str, object] = {"data_dir": tmp_path, "broker_url": "redis://127.0.0.1:6379/3"}
    values.update(overrides)
    return Settings(**values)  # type: ignore[arg-type]


@pytest.mark.parametrize("lease_s", [5.0, 60.0, 900.0])
@pytest.mark.parametrize("hard_limit_s", [5.0, 600.0, 7200.0])
def test_soft_limit_below_hard_limit_below_hard_limit_plus_lease_below_visibility_timeout(
    tmp_path: Path, lease_s: float, hard_limit_s: float
) -> None:
    settings = _settings(
        tmp_path, lease_s=lease_s, lease_heartbeat_s=lease_s / 4, task_time_limit_s=hard_limit_s
    )
    soft, hard, visibility = time_limits_s(settings)
    assert 0 < soft < hard == hard_limit_s < hard + lease_s < visibility
    config = celery_config(settings)
    assert (config["task_soft_time_limit"], config["task_time_limit"]) == (soft, hard)
    assert config["broker_transport_options"] == {"visibility_timeout": visibility}
    # The sweeper passes often enough to find an expired lease within half a lease.
    assert config["beat_schedule"]["sweep-submissions"]["schedule"] <= max(1.0, lease_s / 2)


def test_default_limits_lease_heartbeat_and_resend_interval(tmp_path: Path) -> None:
    settings = _settings(tmp_path)
    assert time_limits_s(settings) == (540.0, 600.0, 1320.0)
    assert (settings.lease_s, settings.lease_heartbeat_s, settings.queued_resend_s) == (60.0, 15.0, 60.0)
    assert celery_config(settings)["beat_schedule"]["sweep-submissions"]["schedule"] == 30.0


def test_a_heartbeat_that_does_not_fit_twice_in_the_lease_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="LEASE_HEARTBEAT_S"):
        _settings(tmp_path, lease_s=20.0, lease_heartbeat_s=15.0)


def test_config_is_json_only_late_ack_prefetch_one(tmp_path: Path) -> None:
    config = celery_config(_settings(tmp_path))
    assert config["task_serializer"] == "json" and config["accept_content"] == ["json"]
    assert config["task_acks_late"] is True
    assert config["task_reject_on_worker_lost"] is True
    assert config["worker_prefetch_multiplier"] == 1
    assert config["task_ignore_result"] is True
    assert config["beat_schedule"]["sweep-submissions"]["task"] == SWEEP_TASK


def test_a_lost_broker_is_retried_for_as_long_as_it_is_away_unless_a_budget_is_set(tmp_path: Path) -> None:
    # Celery's default (100 tries, ~48 min) ends a worker in a long Redis outage; None never gives up
    # (kombu's retry_over_time stops only when max_retries is not None).
    config = celery_config(_settings(tmp_path))
    assert config["broker_connection_retry"] is True
    assert config["broker_connection_max_retries"] is None
    budget = celery_config(_settings(tmp_path, broker_connection_max_retries=5))
    assert budget["broker_connection_max_retries"] == 5
    with pytest.raises(ValueError, match="broker_connection_max_retries"):
        _settings(tmp_path, broker_connection_max_retries=0)  # Celery's 0 means "never retry"


def test_filesystem_broker_gets_shared_folders_not_a_visibility_timeout(tmp_path: Path) -> None:
    settings = _settings(tmp_path, broker_url=f"filesystem://{tmp_path}/broker")
    options = broker_transport_options(settings)
    assert "visibility_timeout" not in options
    assert options["data_folder_in"] == options["data_folder_out"] == f"{tmp_path}/broker/queue"


def test_app_registers_the_task_names_app_sends(tmp_path: Path) -> None:
    celery = create_celery_app(_settings(tmp_path))
    assert {SCORE_TASK, SWEEP_TASK} <= set(celery.tasks)
    task = celery.tasks[SCORE_TASK]
    assert task.acks_late is True and task.max_retries == MAX_TRANSIENT_RETRIES
    # The name app/core/queue.py sends (app never imports worker/, so the names must agree).
    from app.core.queue import SCORE_SUBMISSION_TASK

    assert SCORE_SUBMISSION_TASK == SCORE_TASK


def test_importing_the_worker_app_opens_no_connection() -> None:
    # A database and broker that do not exist: importing must still succeed, creating nothing.
    port = _closed_port()
    env = {
        **os.environ,
        "DATABASE_URL": f"postgresql://nobody@127.0.0.1:{port}/nothing",
        "BROKER_URL": f"redis://127.0.0.1:{port}/0",
    }
    code = (
        "import worker.celery_app as c\n"
        "from worker.runtime import process_database\n"
        "assert process_database._database is None\n"
        "assert c.app.conf.broker_url.endswith('/0')\n"
        "print('ok')\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"


def test_a_refused_database_connection_is_transient() -> None:
    engine = create_engine(f"postgresql+psycopg://nobody@127.0.0.1:{_closed_port()}/x")
    with pytest.raises(sqlalchemy.exc.OperationalError) as caught:
        engine.connect()
    engine.dispose()
    assert is_transient(caught.value)


def test_a_locked_sqlite_database_is_transient(tmp_path: Path) -> None:
    path = tmp_path / "locked.db"
    holder = create_engine(f"sqlite:///{path}", connect_args={"isolation_level": None})
    waiter = create_engine(f"sqlite:///{path}", connect_args={"timeout": 0.05})
    with holder.connect() as conn:
        conn.exec_driver_sql("CREATE TABLE t (x INTEGER)")
        conn.exec_driver_sql("BEGIN EXCLUSIVE")
        with (
            pytest.raises(sqlalchemy.exc.OperationalError, match="database is locked") as caught,
            waiter.begin() as other,
        ):
            other.execute(text("INSERT INTO t VALUES (1)"))
        conn.exec_driver_sql("ROLLBACK")
    holder.dispose()
    waiter.dispose()
    assert is_transient(caught.value)


def test_a_refused_redis_connection_is_transient() -> None:
    client = redis.Redis(host="127.0.0.1", port=_closed_port(), socket_connect_timeout=1)
    with pytest.raises(redis.exceptions.ConnectionError) as caught:
        client.ping()
    assert is_transient(caught.value)


def test_deterministic_failures_are_not_retried(tmp_path: Path) -> None:
    engine = create_engine(f"sqlite:///{tmp_path / 'x.db'}")
    with engine.begin() as conn:
        conn.execute(text("CREATE TABLE t (x INTEGER PRIMARY KEY)"))
        conn.execute(text("INSERT INTO t VALUES (1)"))
    with pytest.raises(sqlalchemy.exc.IntegrityError) as caught, engine.begin() as conn:
        conn.execute(text("INSERT INTO t VALUES (1)"))
    engine.dispose()
    bad_file = InvalidTrajectoryFile("B2_F1.txt", "7 columns, expected 8", 4)
    for exc in (caught.value, bad_file, ValueError("bad"), KeyError("x"), ZeroDivisionError()):
        assert not is_transient(exc), exc


def test_retry_countdown_grows_exponentially_with_jitter_and_is_capped() -> None:
    rng = random.Random(1234)
    for retries in range(10):
        bound = min(RETRY_CAP_S, 2.0**retries)
        samples = [retry_countdown_s(retries, rng) for _ in range(200)]
        assert all(0.5 * bound <= s <= bound for s in samples)
        assert len(set(samples)) == 200  # jittered: no two workers retry in lock-step
    assert retry_countdown_s(30, rng) <= RETRY_CAP_S
