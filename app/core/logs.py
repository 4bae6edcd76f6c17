"""Structured logs: one line per event, carrying the request id and the submission id.

Every process (API, worker, sweeper) calls `configure_logging(settings, process)` once at start.
Production writes one JSON object per line (`ENVIRONMENT=production`, or `LOG_FORMAT=json`):

    {"ts": "2026-12-16T16:02:03.123Z", "level": "INFO", "process": "api", "logger": "app.http",
     "event": "request", "msg": "POST /api/v1/submissions 202 41.2 ms", "request_id": "9f…",
     "submission_id": 17, "method": "POST", "route": "/api/v1/submissions", "status": 202, ...}

Development writes the same fields readably: `16:02:03 INFO api app.http request: POST ... 202
41.2 ms request_id=9f… submission_id=17`. Either way `grep -E '"submission_id": 17[,}]'` (JSON)
or `grep -E 'submission_id=17( |$)'` (text) over the API and worker logs follows one submission
from its upload through queueing, claim and scoring to its result.

The ids come from a per-request / per-task context (`log_context`): the HTTP middleware opens one
for each request (request id from `X-Request-ID`, or a new one), the worker for each task (the
request id travels in the task's headers). A context is a mutable dict held in a ContextVar, so an
id set deep inside a request (the new submission's id) shows on the request's closing line too.
"""

from __future__ import annotations

import contextvars
import json
import logging
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from datetime import UTC, datetime
from typing import Any

from app.core.settings import Settings

_CONTEXT: contextvars.ContextVar[dict[str, Any] | None] = contextvars.ContextVar(
    "drivebench_log_context", default=None
)
#: Fields of every line when known, in this order (then the event's own fields).
CONTEXT_FIELDS = ("request_id", "task_id", "submission_id")
_HANDLER_NAME = "drivebench"
_RESERVED = frozenset(logging.LogRecord("", 0, "", 0, "", None, None).__dict__) | {"message", "asctime"}


def current_context() -> dict[str, Any]:
    """The open context's fields (a copy); empty outside a request or task."""
    return dict(_CONTEXT.get() or {})


def bind(**fields: Any) -> None:
    """Add fields to the open context (no-op outside one): later lines of this request/task carry them."""
    context = _CONTEXT.get()
    if context is not None:
        context.update({k: v for k, v in fields.items() if v is not None})


@contextmanager
def log_context(**fields: Any) -> Iterator[dict[str, Any]]:
    """Open a context for one request or task; lines logged inside carry its fields."""
    context = {k: v for k, v in fields.items() if v is not None}
    token = _CONTEXT.set(context)
    try:
        yield context
    finally:
        _CONTEXT.reset(token)


def event(logger: logging.Logger, name: str, message: str, level: int = logging.INFO, **fields: Any) -> None:
    """Log one structured event: `name` (e.g. "submission.claimed"), a readable message, fields."""
    logger.log(level, message, extra={"event": name, "fields": fields})


def _record_fields(record: logging.LogRecord) -> dict[str, Any]:
    fields: dict[str, Any] = {}
    context = getattr(record, "context", None) or {}
    own = getattr(record, "fields", None) or {}
    for key in CONTEXT_FIELDS:
        value = own.get(key, context.get(key))
        if value is not None:
            fields[key] = value
    for key, value in {**context, **own}.items():
        if key not in fields and value is not None:
            fields[key] = value
    # Anything passed as plain `extra=` by other code.
    for key, value in record.__dict__.items():
        if key not in _RESERVED and key not in ("context", "fields", "event", "process_name"):
            fields.setdefault(key, value)
    return fields


class ContextFilter(logging.Filter):
    """Attaches the open context and the process name to every record (on the handler)."""

    def __init__(self, process: str) -> None:
        super().__init__()
        self.process = process

    def filter(self, record: logging.LogRecord) -> bool:
        record.context = _CONTEXT.get() or {}
        record.process_name = self.process
        return True


def _jsonable(value: Any) -> Any:
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    if isinstance(value, datetime):
        return value.isoformat()
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [_jsonable(v) for v in value]
    return str(value)


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        body: dict[str, Any] = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname,
            "process": getattr(record, "process_name", ""),
            "pid": record.process,
            "logger": record.name,
            "event": getattr(record, "event", "log"),
            "msg": record.getMessage(),
        }
        for key, value in _record_fields(record).items():
            body.setdefault(key, _jsonable(value))
        if record.exc_info:
            body["exc"] = self.formatException(record.exc_info)
        return json.dumps(body, ensure_ascii=False, separators=(", ", ": "))


class TextFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        when = datetime.fromtimestamp(record.created).strftime("%H:%M:%S")
        name = getattr(record, "event", None)
        head = f"{when} {record.levelname} {getattr(record, 'process_name', '')} {record.name}"
        text = f"{head} {name}: {record.getMessage()}" if name else f"{head}: {record.getMessage()}"
        tail = " ".join(f"{k}={v}" for k, v in _record_fields(record).items() if k in CONTEXT_FIELDS)
        if tail:
            text = f"{text} {tail}"
        if record.exc_info:
            text = f"{text}\n{self.formatException(record.exc_info)}"
        return text


def configure_logging(settings: Settings, process: str, stream: Any = None) -> logging.Handler:
    """Install the one handler on the root logger (idempotent: a second call replaces the first)."""
    handler = logging.StreamHandler(stream or sys.stderr)
    handler.set_name(_HANDLER_NAME)
    handler.setFormatter(JsonFormatter() if settings.json_logs else TextFormatter())
    handler.addFilter(ContextFilter(process))
    root = logging.getLogger()
    for existing in list(root.handlers):
        if existing.get_name() == _HANDLER_NAME:
            root.removeHandler(existing)
    root.addHandler(handler)
    root.setLevel(settings.log_level)
    # Each request gets one line of ours (`app.http`); uvicorn's own access line would repeat it.
    logging.getLogger("uvicorn.access").disabled = True
    return handler
