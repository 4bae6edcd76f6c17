"""Structured logs: JSON or text lines with the request and submission ids; X-Request-ID round trip."""

from __future__ import annotations

import io
import json
import logging
from typing import Any

import pytest

from app.core import logs
from app.core.settings import Settings


def _capture(settings: Settings) -> tuple[io.StringIO, logging.Handler]:
    stream = io.StringIO()
    handler = logs.configure_logging(settings, "api", stream=stream)
    return stream, handler


def test_json_lines_carry_the_context_ids_and_the_event_fields() -> None:
    stream, handler = _capture(Settings(log_format="json"))
    try:
        with logs.log_context(request_id="req-1"):
            logs.bind(submission_id=17)
            logs.event(logging.getLogger("t"), "submission.scored", "done", track="odometry")
        logging.getLogger("t").info("outside %s", "any context")
    finally:
        logging.getLogger().removeHandler(handler)
    first, second = (json.loads(line) for line in stream.getvalue().splitlines())
    assert (first["event"], first["msg"], first["process"]) == ("submission.scored", "done", "api")
    assert (first["request_id"], first["submission_id"], first["track"]) == ("req-1", 17, "odometry")
    assert (second["event"], second["msg"]) == ("log", "outside any context")
    assert "request_id" not in second


def test_text_lines_are_readable_and_end_with_the_ids() -> None:
    stream, handler = _capture(Settings(log_format="text"))
    try:
        with logs.log_context(request_id="req-2", submission_id=5):
            logs.event(logging.getLogger("t"), "task.started", "scoring started")
    finally:
        logging.getLogger().removeHandler(handler)
    line = stream.getvalue().strip()
    assert "INFO api t task.started: scoring started" in line
    assert line.endswith("request_id=req-2 submission_id=5")


def test_production_defaults_to_json_and_development_to_text() -> None:
    secret = "x" * 40
    assert Settings(environment="production", secret_key=secret).json_logs
    assert not Settings(environment="development").json_logs
    assert not Settings(environment="production", secret_key=secret, log_format="text").json_logs
    assert Settings(log_level="debug").log_level == "DEBUG"
    with pytest.raises(ValueError, match="log_level"):
        Settings(log_level="loud")


def test_a_request_id_is_returned_accepted_when_plain_and_replaced_when_not(client: Any) -> None:
    fresh = client.get("/api/v1/health/live")
    assert len(fresh.headers["x-request-id"]) == 32
    given = client.get("/api/v1/health/live", headers={"X-Request-ID": "lb-42.abc"})
    assert given.headers["x-request-id"] == "lb-42.abc"
    hostile = client.get("/api/v1/health/live", headers={"X-Request-ID": "a b{}" + "x" * 200})
    assert hostile.headers["x-request-id"] != "a b" and len(hostile.headers["x-request-id"]) == 32


def test_one_line_per_request_and_probes_only_at_debug(client: Any, caplog: Any) -> None:
    caplog.set_level(logging.DEBUG, logger="app.http")
    client.get("/api/v1/health/live")
    client.get("/api/v1/benchmark")
    lines = [(r.levelno, r.getMessage().split(" ")[1]) for r in caplog.records if r.name == "app.http"]
    assert lines == [(logging.DEBUG, "/api/v1/health/live"), (logging.INFO, "/api/v1/benchmark")]
