"""The FastAPI application: `create_app()` wires settings, database, task queue, routers and errors.

Run it with `uvicorn --factory app.main:create_app` (or `drivebench api`). Nothing is connected at
import time; the engine and the Celery client are created lazily per process and closed on shutdown.

Errors: every expected failure is an `HTTPError` (4xx with `{"error": code, "detail": text}`),
request validation failures are 422 in the same shape, a uniqueness race is 409, a database that
is down or locked is 503,
and only a real bug reaches the catch-all, which logs it and returns a generic 500 JSON.
"""

from __future__ import annotations

import gc
import logging
import uuid
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import anyio.to_thread
from fastapi import FastAPI, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError
from sqlalchemy.exc import DataError, DisconnectionError, IntegrityError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.core.apidocs import install_api_docs
from app.core.db import Database, is_database_busy
from app.core.deps import request_slots
from app.core.errors import HTTPError, UserError
from app.core.http import MicroCache, PublicPageCache
from app.core.http_guards import RequestGuards, SecurityHeaders
from app.core.logs import configure_logging
from app.core.observability import RequestObservability
from app.core.queue import TaskQueue
from app.core.settings import Settings, get_settings
from app.operations import events as submission_events
from app.operations.endpoints import health_router, metrics_router
from app.scoring.errors import ScoringError

log = logging.getLogger(__name__)

API_PREFIX = "/api/v1"


def error_response(
    status: int, code: str, detail: str, headers: dict[str, str] | None = None
) -> JSONResponse:
    return JSONResponse({"error": code, "detail": detail}, status_code=status, headers=headers)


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
        if is_database_busy(exc):
            # Another writer held SQLite's lock past the busy timeout: nothing was written.
            log.warning("database busy: %s", exc)
            return error_response(
                503,
                "database_busy",
                "the database is busy with another write; nothing was changed, retry shortly",
                {"Retry-After": "2"},
            )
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


MIN_SPARE_THREADS = 8


def refresh_stale_boards(database: Database) -> None:
    """Rebuild the leaderboards whose read model was built for other versions (a new scorer)."""
    from app.submissions.standings import ensure_current

    try:
        with database.session() as db:
            rebuilt = ensure_current(db)
        if rebuilt:
            log.info("rebuilt the leaderboards of %s for the current versions", ", ".join(rebuilt))
    except Exception as exc:  # an unmigrated or unreachable database: health and requests report it
        log.warning("could not check the leaderboards' read model at start-up: %s", exc)


def ensure_thread_capacity(db_slots: int) -> None:
    """Give the worker-thread pool room for every database slot plus requests that need none."""
    limiter = anyio.to_thread.current_default_thread_limiter()
    limiter.total_tokens = max(limiter.total_tokens, db_slots + MIN_SPARE_THREADS)


def create_app(
    settings: Settings | None = None, *, database: Database | None = None, queue: TaskQueue | None = None
) -> FastAPI:
    """The application for `settings` (default: the environment's)."""
    settings = settings or get_settings()
    configure_logging(settings, "api")
    submission_events.install()
    database = database or Database.from_settings(settings)
    queue = queue or TaskQueue(settings.broker_url)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        ensure_thread_capacity(settings.db_pool_size)
        await run_in_threadpool(refresh_stale_boards, database)
        # What exists now (modules, routes, templates, the ORM's registries: ~140 000 objects) lives
        # as long as the process: keep it out of the collector. A full collection that walks it
        # stops the whole process, event loop included, for ~100 ms on this machine (5 ms frozen),
        # which was the tail of every read (bench/README.md, bench_read.py).
        gc.collect()
        gc.freeze()
        yield
        gc.unfreeze()  # an app made and closed in a longer-lived process (tests) leaves nothing pinned
        database.dispose()
        queue.close()

    app = FastAPI(
        title="drivebench",
        summary="Segway DRIVE benchmark leaderboard: submissions, scores and rankings",
        version="1",
        docs_url=None,  # served offline by install_api_docs (FastAPI's pages load a CDN)
        redoc_url=None,
        openapi_url="/api/openapi.json",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.database = database
    app.state.queue = queue
    app.state.db_slots = request_slots(settings.db_pool_size)
    app.state.public_cache = MicroCache(settings.public_cache_s)

    from app.accounts.endpoints import router as accounts
    from app.benchmarks.endpoints import router as benchmark
    from app.leaderboard.endpoints import router as leaderboards
    from app.submissions.endpoints import router as submissions

    for router in (benchmark, submissions, leaderboards, accounts, health_router()):
        app.include_router(router, prefix=API_PREFIX)
    install_error_handlers(app)
    install_api_docs(app)
    from app.pages import install_pages

    install_pages(app)
    app.add_middleware(
        RequestGuards,
        upload_limit_bytes=settings.max_upload_bytes,
        upload_prefixes=(f"{API_PREFIX}/submissions", "/submit"),
    )
    app.include_router(metrics_router())
    # Anonymous board pages rendered less than PUBLIC_CACHE_S ago are answered before routing.
    app.add_middleware(
        PublicPageCache,
        cache=app.state.public_cache,
        prefixes=(
            f"{API_PREFIX}/leaderboards/",
            f"{API_PREFIX}/benchmark",
            f"{API_PREFIX}/status",
            "/leaderboards/",
        ),
    )
    app.add_middleware(SecurityHeaders, docs_paths=("/api/docs", "/api/redoc"))
    app.add_middleware(RequestObservability)  # outermost: ids, one log line and metrics per request
    return app
