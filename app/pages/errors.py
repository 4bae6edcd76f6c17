"""HTML error pages for the browser routes; `/api/` keeps its JSON errors.

The JSON handlers of `app.main.install_error_handlers` decide the status, the message and the
headers (Retry-After of a 429 or 503) for every error. For a browser route this module calls the
same handler and renders its answer as a page, so both kinds of route agree on what went wrong.
"""

from __future__ import annotations

import json
from collections.abc import Awaitable, Callable
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import WebSocketRequestValidationError
from starlette.responses import Response

from app.pages.web import render

Handler = Callable[[Request, Exception], Awaitable[Response] | Response]

TITLES = {
    400: "Bad request",
    401: "Please log in",
    403: "Not allowed",
    404: "Not found",
    405: "Method not allowed",
    409: "Conflict",
    413: "Upload too large",
    422: "Invalid input",
    429: "Too many requests",
    500: "Internal error",
    503: "Service busy",
}


MACHINE_PREFIXES = ("/api/", "/static/", "/-/")
"""Paths for programs (the JSON API, files, operations endpoints such as `/-/metrics`): JSON errors."""


def is_browser_path(path: str) -> bool:
    return not path.startswith(MACHINE_PREFIXES) and path != "/api"


def _retry_text(seconds: str | None) -> str | None:
    if seconds is None or not seconds.isdigit():
        return None
    value = int(seconds)
    if value < 120:
        return f"{value} seconds"
    if value < 7200:
        return f"{round(value / 60)} minutes"
    return f"{round(value / 3600)} hours"


def _as_page(request: Request, answer: Response) -> Response:
    try:
        body: dict[str, Any] = json.loads(bytes(answer.body))
    except (ValueError, TypeError):
        body = {}
    status = answer.status_code
    headers = {k: v for k, v in answer.headers.items() if k.lower() in ("retry-after", "www-authenticate")}
    return render(
        request,
        "error.html",
        {
            "status": status,
            "title": TITLES.get(status, "Error"),
            "code": body.get("error", "error"),
            "detail": body.get("detail", ""),
            "retry_after": _retry_text(answer.headers.get("retry-after")),
        },
        status_code=status,
        headers=headers,
    )


def install_html_errors(app: FastAPI) -> None:
    """Wrap every installed exception handler: browser routes get the handler's answer as a page."""
    for key, handler in list(app.exception_handlers.items()):
        if key is WebSocketRequestValidationError:
            continue
        app.exception_handlers[key] = _wrap(handler)


def _wrap(handler: Handler) -> Callable[[Request, Exception], Awaitable[Response]]:
    async def page_or_json(request: Request, exc: Exception) -> Response:
        answer = handler(request, exc)
        if not isinstance(answer, Response):
            answer = await answer
        if not is_browser_path(request.url.path) or not answer.headers.get("content-type", "").startswith(
            "application/json"
        ):
            return answer
        return _as_page(request, answer)

    return page_or_json
