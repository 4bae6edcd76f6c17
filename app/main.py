"""The FastAPI application: `create_app()` wires settings, database, task queue, routers and errors.

Run it with `uvicorn --factory app.main:create_app` (or `drivebench api`). Nothing is connected at
import time; the engine and the Celery client are created lazily per process and closed on shutdown.

Errors: every expected failure is an `HTTPError` (4xx with `{"error": code, "detail": text}`),
request validation failures are 422 in the same shape, a uniqueness race is 409, a database that
is down or locked is 503,
and only a real bug reaches the catch-all, which logs it and returns a generic 500 JSON.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import APIRouter, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError
from sqlalchemy.exc import DataError, DisconnectionError, IntegrityError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.core.db import Database, ping
from app.core.errors import HTTPError, UserError
from app.core.queue import TaskQueue
from app.core.settings import Settings, get_settings
from app.scoring.errors import ScoringError

log = logging.getLogger(__name__)

API_PREFIX = "/api/v1"
MULTIPART_OVERHEAD_BYTES = 1 << 20


def error_response(
    status: int, code: str, detail: str, headers: dict[str, str] | None = None
) -> JSONResponse:
    return JSONResponse({"error": code, "detail": detail}, status_code=status, headers=headers)


class BodySizeLimit:
    """Refuse request bodies above `max_bytes` on upload routes while they stream (413), before
    they are spooled: a `Content-Length` above the limit is refused at once; a chunked body is cut
    off when the running count exceeds it."""

    def __init__(self, app: ASGIApp, max_bytes: int, prefixes: tuple[str, ...]) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.prefixes = prefixes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (
            scope["type"] != "http"
            or scope["method"] != "POST"
            or not scope["path"].startswith(self.prefixes)
        ):
            await self.app(scope, receive, send)
            return
        detail = f"request body larger than {self.max_bytes} bytes"
        for key, value in scope.get("headers", []):
            if key == b"content-length" and value.isdigit() and int(value) > self.max_bytes:
                await error_response(413, "upload_too_large", detail)(scope, receive, send)
                return
        received = 0
        refused = False

        async def limited_receive() -> Message:
            nonlocal received, refused
            if refused:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    refused = True
                    await error_response(413, "upload_too_large", detail)(scope, receive, send)
                    return {"type": "http.disconnect"}
            return message

        async def guarded_send(message: Message) -> None:
            if not refused:
                await send(message)

        await self.app(scope, limited_receive, guarded_send)


def _validation_detail(exc: RequestValidationError | ValidationError) -> str:
    parts = []
    for error in exc.errors()[:5]:
        where = ".".join(str(p) for p in error.get("loc", ()) if p != "body") or "request"
        parts.append(f"{where}: {error.get('msg', 'invalid')}")
    return "; ".join(parts) or "invalid request"


def install_error_handlers(app: FastAPI) -> None:
    async def http_error(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, HTTPError)
        return error_response(exc.status_code, exc.code, exc.detail, exc.headers)

    async def user_error(_: Request, exc: Exception) -> JSONResponse:
        return error_response(400, "bad_input", str(exc))

    async def scoring_error(_: Request, exc: Exception) -> JSONResponse:
        return error_response(422, "invalid_input", str(exc))

    async def validation_error(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        return error_response(422, "invalid_request", _validation_detail(exc))

    async def model_validation_error(_: Request, exc: Exception) -> JSONResponse:
        # A schema built inside an endpoint (e.g. from form fields) refused a value.
        assert isinstance(exc, ValidationError)
        return error_response(422, "invalid_request", _validation_detail(exc))

    async def data_error(_: Request, exc: Exception) -> JSONResponse:
        # The database refused a value the schemas let through (a NUL byte in text, a string longer
        # than its column, a number out of the column's range): bad input, nothing was written.
        log.info("value refused by the database: %s", exc)
        return error_response(
            422,
            "invalid_value",
            "a value is not storable: too long, out of range, or it contains a NUL character",
        )

    async def starlette_http(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StarletteHTTPException)
        codes = {404: "not_found", 405: "method_not_allowed", 400: "bad_request", 413: "upload_too_large"}
        return error_response(
            exc.status_code,
            codes.get(exc.status_code, "http_error"),
            str(exc.detail),
            dict(exc.headers or {}),
        )

    async def database_unavailable(_: Request, exc: Exception) -> JSONResponse:
        log.warning("database unavailable: %s", exc)
        return error_response(
            503, "unavailable", "the database is busy or unreachable; retry shortly", {"Retry-After": "5"}
        )

    async def integrity_conflict(_: Request, exc: Exception) -> JSONResponse:
        # A uniqueness race the services could not see coming (two concurrent creations of the same
        # name): the transaction was rolled back, so retrying is safe.
        log.info("integrity conflict: %s", exc)
        return error_response(
            409, "conflict", "the request conflicts with a concurrent change (a duplicate); retry it"
        )

    async def internal_error(request: Request, exc: Exception) -> JSONResponse:
        reference = uuid.uuid4().hex[:12]
        log.error("internal error %s on %s %s", reference, request.method, request.url.path, exc_info=exc)
        return error_response(
            500, "internal_error", f"internal error (reference {reference}); it has been logged"
        )

    app.add_exception_handler(HTTPError, http_error)
    app.add_exception_handler(UserError, user_error)
    app.add_exception_handler(ScoringError, scoring_error)
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(ValidationError, model_validation_error)
    app.add_exception_handler(DataError, data_error)
    app.add_exception_handler(StarletteHTTPException, starlette_http)
    app.add_exception_handler(IntegrityError, integrity_conflict)
    for unavailable in (OperationalError, DisconnectionError, PoolTimeout):
        app.add_exception_handler(unavailable, database_unavailable)
    app.add_exception_handler(Exception, internal_error)


def health_router() -> APIRouter:
    router = APIRouter(tags=["health"])

    @router.get("/health")
    def health(request: Request) -> JSONResponse:
        """`{"database": "ok"|error, "broker": "ok"|error, "workers": n}`; 503 when the database is down."""
        database: Database = request.app.state.database
        queue: TaskQueue = request.app.state.queue
        settings: Settings = request.app.state.settings
        body: dict[str, Any] = {}
        try:
            with database.session() as db:
                ping(db)
            body["database"] = "ok"
        except Exception as exc:
            body["database"] = f"error: {type(exc).__name__}"
        try:
            queue.ping_broker()
            body["broker"] = "ok"
            body["workers"] = queue.count_workers(settings.worker_ping_timeout_s)
        except Exception as exc:
            body["broker"] = f"error: {type(exc).__name__}"
            body["workers"] = 0
        return JSONResponse(body, status_code=200 if body["database"] == "ok" else 503)

    return router


def create_app(
    settings: Settings | None = None, *, database: Database | None = None, queue: TaskQueue | None = None
) -> FastAPI:
    """The application for `settings` (default: the environment's)."""
    settings = settings or get_settings()
    database = database or Database(settings.database_url, echo=settings.sql_echo)
    queue = queue or TaskQueue(settings.broker_url)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        yield
        database.dispose()
        queue.close()

    app = FastAPI(
        title="drivebench",
        summary="Segway DRIVE benchmark leaderboard: submissions, scores and rankings",
        version="1",
        docs_url="/api/docs",
        redoc_url=None,
        openapi_url="/api/openapi.json",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.database = database
    app.state.queue = queue

    from app.accounts.endpoints import router as accounts
    from app.benchmarks.endpoints import router as benchmark
    from app.leaderboard.endpoints import router as leaderboards
    from app.submissions.endpoints import router as submissions

    for router in (benchmark, submissions, leaderboards, accounts, health_router()):
        app.include_router(router, prefix=API_PREFIX)
    install_error_handlers(app)
    from app.pages import install_pages

    install_pages(app)
    app.add_middleware(
        BodySizeLimit,
        max_bytes=settings.max_upload_bytes + MULTIPART_OVERHEAD_BYTES,
        prefixes=(f"{API_PREFIX}/submissions", "/submit"),
    )
    return app
