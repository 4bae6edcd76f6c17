"""The host's view with real processes (PostgreSQL + Redis + uvicorn API + a Celery worker):
health counts the worker from its heartbeats, both processes' Prometheus metrics show exactly the
counts one submission caused, and `grep` on the submission id follows it across both logs."""

from __future__ import annotations

import json
import re
import signal
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.e2e.procs import free_port, wait_for
from tests.e2e.stack import Stack, prepare_database, service_env, submit, wait_terminal
from tests.service_helpers import trajectory_archive

pytestmark = [pytest.mark.services, pytest.mark.timeout(300)]

SAMPLE = re.compile(r"^(?P<name>[a-zA-Z_:][a-zA-Z0-9_:]*)(?:\{(?P<labels>.*)\})? (?P<value>\S+)$")


def scrape(url: str) -> dict[tuple[str, frozenset[tuple[str, str]]], float]:
    """{(metric name, labels): value} of a Prometheus text exposition."""
    response = httpx.get(url, timeout=10)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/plain")
    samples: dict[tuple[str, frozenset[tuple[str, str]]], float] = {}
    for line in response.text.splitlines():
        match = SAMPLE.match(line)
        if line.startswith("#") or not match:
            continue
        labels = frozenset(re.findall(r'(\w+)="([^"]*)"', match["labels"] or ""))
        samples[(match["name"], labels)] = float(match["value"])
    return samples


def value(samples: dict[tuple[str, frozenset[tuple[str, str]]], float], name: str, **labels: str) -> float:
    return samples.get((name, frozenset(labels.items())), 0.0)


def json_lines(text: str) -> list[dict[str, Any]]:
    lines = []
    for line in text.splitlines():
        if line.startswith("{"):
            lines.append(json.loads(line))
    return lines


def test_one_submission_shows_in_health_metrics_and_logs_of_api_and_worker(
    tmp_path: Path, pg_url: str, redis_broker: str
) -> None:
    token = prepare_database(pg_url, tmp_path / "bench")
    worker_port = free_port()
    env = service_env(
        pg_url,
        redis_broker,
        tmp_path / "data",
        HEARTBEAT_INTERVAL_S="0.5",
        WORKER_METRICS_PORT=str(worker_port),
    )
    stack = Stack(env=env, log_dir=tmp_path / "logs")
    try:
        worker = stack.start_worker("w1@obs")
        api = stack.start_api()
        # Counted from its heartbeat row, at once (the first beat is written before "ready").
        assert stack.health() == {"database": "ok", "broker": "ok", "workers": 1}
        live = httpx.get(f"{stack.url}/api/v1/health/live", timeout=5)
        assert (live.status_code, live.json()) == (200, {"status": "alive"})
        ready = httpx.get(f"{stack.url}/api/v1/health/ready", timeout=5)
        assert ready.status_code == 200
        assert ready.json() == {"status": "ready", "database": "ok", "broker": "ok", "workers": 1}

        created = submit(stack.url, token, trajectory_archive(), track="odometry", method="observed")
        submission_id = int(created["id"])
        final = wait_terminal(stack.url, token, [submission_id], timeout_s=120)
        assert final[submission_id]["status"] == "scored"

        api_metrics = scrape(f"{stack.url}/-/metrics")
        route = "/api/v1/submissions"
        assert (
            value(api_metrics, "drivebench_http_requests_total", method="POST", route=route, status="202")
            == 1
        )
        assert (
            value(api_metrics, "drivebench_http_request_duration_seconds_count", method="POST", route=route)
            == 1
        )
        assert (
            value(
                api_metrics, "drivebench_submission_transitions_total", from_status="new", to_status="queued"
            )
            == 1
        )
        assert value(api_metrics, "drivebench_submissions", track="odometry", status="scored") == 1
        assert value(api_metrics, "drivebench_queue_depth") == 0
        assert value(api_metrics, "drivebench_workers_alive") == 1
        assert value(api_metrics, "drivebench_database_up") == 1
        # The status polls are counted under the route template, never the raw path.
        polls = value(
            api_metrics,
            "drivebench_http_requests_total",
            method="GET",
            route="/api/v1/submissions/{submission_id}",
            status="200",
        )
        assert polls >= 1

        def worker_metrics() -> dict[tuple[str, frozenset[tuple[str, str]]], float] | None:
            samples = scrape(f"http://127.0.0.1:{worker_port}/metrics")
            done = value(
                samples, "drivebench_tasks_total", task="scoring.score_submission", state="succeeded"
            )
            return samples if done == 1 else None

        samples = wait_for(worker_metrics, timeout_s=30, what="the worker's metrics to show the task")
        assert value(samples, "drivebench_tasks_total", task="scoring.score_submission", state="started") == 1
        assert (
            value(
                samples, "drivebench_submission_transitions_total", from_status="queued", to_status="running"
            )
            == 1
        )
        assert (
            value(
                samples, "drivebench_submission_transitions_total", from_status="running", to_status="scored"
            )
            == 1
        )
        assert (
            value(samples, "drivebench_scoring_duration_seconds_count", track="odometry", outcome="scored")
            == 1
        )
        assert value(samples, "drivebench_upload_to_score_seconds_count", track="odometry") == 1
        assert value(samples, "drivebench_worker_heartbeats_total", worker="w1@obs") >= 1

        # Logs: one JSON object per line; the submission id threads upload -> result across both.
        api_lines = [line for line in json_lines(api.log()) if line.get("submission_id") == submission_id]
        worker_lines = [
            line for line in json_lines(worker.log()) if line.get("submission_id") == submission_id
        ]
        api_events = [line["event"] for line in api_lines]
        worker_events = [line["event"] for line in worker_lines]
        assert api_events[:3] == ["submission.uploaded", "task.sent", "request"], api_events
        for expected in ("task.started", "submission.running", "submission.scored", "task.finished"):
            assert expected in worker_events, worker_events
        order = [worker_events.index(e) for e in ("task.started", "submission.running", "submission.scored")]
        assert order == sorted(order)
        upload_request = next(line for line in api_lines if line["event"] == "request")
        assert (upload_request["method"], upload_request["status"]) == ("POST", 202)
        # The upload's request id reaches the worker in the task's headers.
        request_id = upload_request["request_id"]
        assert {line["request_id"] for line in api_lines[:3]} == {request_id}
        assert {line.get("request_id") for line in worker_lines if line["event"] != "worker.heartbeat"} == {
            request_id
        }
        # The same id is greppable in the raw text of both logs.
        needle = f'"submission_id": {submission_id},'
        assert sum(needle in line for line in api.log().splitlines()) >= 3
        assert sum(needle in line for line in worker.log().splitlines()) >= 4

        # A worker that dies without a clean shutdown drops out once its heartbeats age (3 beats).
        worker.stop(signal.SIGKILL, grace_s=5)
        wait_for(lambda: stack.health()["workers"] == 0, timeout_s=30, what="the dead worker to age out")
    finally:
        stack.stop()
