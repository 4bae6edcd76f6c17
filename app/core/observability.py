"""Prometheus metrics of every process, and the HTTP middleware that measures and logs each request.

Metrics (all prefixed `drivebench_`; docs/operations.md says what each means and what to alert on):
- `http_requests_total{method,route,status}` and `http_request_duration_seconds{method,route}`:
  route is the template (`/api/v1/submissions/{submission_id}`), never the raw path, so the label
  set stays small; unmatched paths are `<unmatched>`.
- `submission_transitions_total{from_status,to_status}`: every committed status change, in the
  process that made it (upload in the API, claim and result in a worker, re-queue in the sweeper).
- `scoring_duration_seconds{track,outcome}`, `upload_to_score_seconds{track}`: worker side.
- `tasks_total{task,state}`: Celery task starts, successes, retries and failures.
- `worker_heartbeats_total{worker}`: beats written by each worker.
- `sweeper_actions_total{action}`: `resent` (a queued submission's message sent again), `requeued`
  (an expired lease put back to queued), `failed` (attempts used up), `send_error`.
- `quota_refusals_total{route}`, `login_throttled_total{route}`: 429s by cause.
- State read from the database at scrape time (`app.operations.metrics`): submissions by track and
  status, queue depth and the age of its oldest entry, workers alive and each one's heartbeat age.

Multi-process mode: when `PROMETHEUS_MULTIPROC_DIR` is set (before this module is imported) every
process writes its samples to files there and a scrape merges them, so uvicorn workers, Celery pool
processes and the sweeper on one host add up; `drivebench api` / `worker` create such a folder when
none is given and `serve` shares one between all its children.
"""

from __future__ import annotations

import logging
import os
import re
import time
import uuid
from typing import Any

from prometheus_client import (
    CONTENT_TYPE_LATEST,
    REGISTRY,
    CollectorRegistry,
    Counter,
    Histogram,
    generate_latest,
)
from prometheus_client.multiprocess import MultiProcessCollector
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.core.logs import event, log_context

log = logging.getLogger("app.http")

MULTIPROC_ENV = "PROMETHEUS_MULTIPROC_DIR"
REQUEST_ID_HEADER = "x-request-id"
_REQUEST_ID = re.compile(r"^[A-Za-z0-9._:\-]{1,128}$")
UNMATCHED_ROUTE = "<unmatched>"
QUIET_PREFIXES = ("/api/v1/health", "/-/metrics")

_LATENCY_BUCKETS_S = (0.002, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0)
_SCORING_BUCKETS_S = (0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1200.0)
_WAIT_BUCKETS_S = (0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0, 3600.0, 14400.0)

HTTP_REQUESTS = Counter(
    "drivebench_http_requests_total",
    "HTTP requests by route template and status",
    ["method", "route", "status"],
)
HTTP_LATENCY = Histogram(
    "drivebench_http_request_duration_seconds",
    "HTTP request latency by route template",
    ["method", "route"],
    buckets=_LATENCY_BUCKETS_S,
)
SUBMISSION_TRANSITIONS = Counter(
    "drivebench_submission_transitions_total",
    "Committed submission status changes (from_status 'new' for an upload)",
    ["from_status", "to_status"],
)
SCORING_DURATION = Histogram(
    "drivebench_scoring_duration_seconds",
    "Wall time of one scoring task, by track and outcome",
    ["track", "outcome"],
    buckets=_SCORING_BUCKETS_S,
)
UPLOAD_TO_SCORE = Histogram(
    "drivebench_upload_to_score_seconds",
    "Time from upload to a stored score, by track",
    ["track"],
    buckets=_WAIT_BUCKETS_S,
)
TASKS = Counter("drivebench_tasks_total", "Celery tasks by name and state", ["task", "state"])
WORKER_HEARTBEATS = Counter(
    "drivebench_worker_heartbeats_total", "Heartbeats written by each worker", ["worker"]
)
SWEEPER_ACTIONS = Counter(
    "drivebench_sweeper_actions_total",
    "What the sweeper did: resent, requeued, failed, send_error",
    ["action"],
)
QUOTA_REFUSALS = Counter("drivebench_quota_refusals_total", "Uploads refused by the quota (429)", ["route"])
LOGIN_THROTTLED = Counter(
    "drivebench_login_throttled_total", "Logins refused by the throttle (429)", ["route"]
)


def multiprocess_dir() -> str | None:
    return os.environ.get(MULTIPROC_ENV) or None


def exposition(extra: CollectorRegistry | None = None) -> tuple[bytes, str]:
    """The text exposition of this process's metrics (or of every process sharing the multi-process
    folder), followed by `extra` (state read at scrape time)."""
    folder = multiprocess_dir()
    if folder is not None:
        merged = CollectorRegistry()
        MultiProcessCollector(merged, path=folder)
        body = generate_latest(merged)
    else:
        body = generate_latest(REGISTRY)
    if extra is not None:
        body += generate_latest(extra)
    return body, CONTENT_TYPE_LATEST


def count_sweep(*, resent: int, failed: int, send_errors: int) -> None:
    """One sweeper pass's actions (re-queues of expired leases are counted where they commit, as
    `running -> queued` transitions, by `app.operations.events`)."""
    for action, n in (("resent", resent), ("failed", failed), ("send_error", send_errors)):
        if n:
            SWEEPER_ACTIONS.labels(action=action).inc(n)


def _route_template(scope: Scope) -> str:
    """The matched route's template (`/api/v1/submissions/{submission_id}`), rebuilt from the path
    and its parameters so it does not depend on how the router nests prefixes; `<unmatched>` when
    no route matched (a 404 from the router), so random paths never create label values."""
    if scope.get("route") is None and scope.get("endpoint") is None:
        return UNMATCHED_ROUTE
    template = str(scope.get("path", ""))
    for name, value in (scope.get("path_params") or {}).items():
        segment = re.escape(str(value))
        template = re.sub(rf"(?<=/){segment}(?=/|$)", "{" + str(name) + "}", template, count=1)
    return template


def _request_id(scope: Scope) -> str:
    for key, value in scope.get("headers", []):
        if key == b"x-request-id":
            text = value.decode("latin-1").strip()
            if _REQUEST_ID.match(text):
                return text
            break
    return uuid.uuid4().hex


def _count_refusal(route: str, method: str, status: int) -> None:
    if status != 429:
        return
    if method == "POST" and route.endswith("/submissions"):
        QUOTA_REFUSALS.labels(route=route).inc()
    elif "token" in route or "login" in route:
        LOGIN_THROTTLED.labels(route=route).inc()


class RequestObservability:
    """Outermost ASGI middleware: a request id (accepted from `X-Request-ID` when it is a plain token,
    else new) returned in the response, one log line per request, and the request metrics.

    Successful probes and scrapes (`quiet_prefixes`: a balancer asks every few seconds) are logged at
    DEBUG, so the INFO log stays a record of what users did; they are counted all the same."""

    def __init__(self, app: ASGIApp, quiet_prefixes: tuple[str, ...] = QUIET_PREFIXES) -> None:
        self.app = app
        self.quiet_prefixes = quiet_prefixes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        request_id = _request_id(scope)
        started = time.perf_counter()
        status = 500

        async def send_with_id(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
                headers = [(k, v) for k, v in message.get("headers", []) if k.lower() != b"x-request-id"]
                headers.append((b"x-request-id", request_id.encode("latin-1")))
                message = {**message, "headers": headers}
            await send(message)

        with log_context(request_id=request_id) as context:
            try:
                await self.app(scope, receive, send_with_id)
            finally:
                self._record(scope, status, time.perf_counter() - started, context)

    def _record(self, scope: Scope, status: int, elapsed_s: float, context: dict[str, Any]) -> None:
        method = str(scope.get("method", ""))
        route = _route_template(scope)
        HTTP_REQUESTS.labels(method=method, route=route, status=str(status)).inc()
        HTTP_LATENCY.labels(method=method, route=route).observe(elapsed_s)
        _count_refusal(route, method, status)
        path_params = scope.get("path_params") or {}
        if "submission_id" not in context:
            for key in ("submission_id", "id"):
                if key in path_params and "submission" in route:
                    context["submission_id"] = path_params[key]
                    break
        client = scope.get("client")
        quiet = status < 400 and str(scope.get("path", "")).startswith(self.quiet_prefixes)
        event(
            log,
            "request",
            f"{method} {scope.get('path', '')} {status} {elapsed_s * 1000:.1f} ms",
            logging.DEBUG if quiet else logging.INFO,
            method=method,
            path=scope.get("path", ""),
            route=route,
            status=status,
            duration_ms=round(elapsed_s * 1000, 2),
            client=client[0] if client else None,
        )
