"""Health and metrics endpoints for load balancers, orchestrators and Prometheus.

- `GET /api/v1/health/live`: the process is up and serving (no I/O at all): restart it when this fails.
- `GET /api/v1/health/ready`: the database and the broker answer: route traffic to it when 200, 503
  otherwise. Body: `{"status": "ready"|"not ready", "database", "broker", "workers"}`.
- `GET /api/v1/health`: DESIGN §9's summary `{"database", "broker", "workers"}` (503 when the database
  is down), as fast as readiness: live workers are counted from their heartbeat rows.
- `GET /-/metrics`: Prometheus text exposition (outside `/api/v1` and away from `/metrics`, which is
  the metric-definitions page).
"""

from __future__ import annotations

from datetime import UTC, datetime

from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse

from app.core.db import Database
from app.core.observability import exposition
from app.core.settings import Settings
from app.operations.metrics import state_registry
from app.operations.service import BrokerCheck, readiness

METRICS_PATH = "/-/metrics"
NO_STORE = {"Cache-Control": "no-store"}


def _broker_check(request: Request) -> BrokerCheck:
    check: BrokerCheck | None = getattr(request.app.state, "broker_check", None)
    if check is None:
        check = BrokerCheck(request.app.state.queue)
        request.app.state.broker_check = check
    return check


def health_router() -> APIRouter:
    router = APIRouter(tags=["health"])

    @router.get("/health/live")
    def live() -> JSONResponse:
        """`{"status": "alive"}`: the process answers requests (nothing else is checked)."""
        return JSONResponse({"status": "alive"}, headers=NO_STORE)

    @router.get("/health/ready")
    def ready(request: Request) -> JSONResponse:
        """200 when the database and the broker are reachable, else 503; with the live worker count."""
        database: Database = request.app.state.database
        settings: Settings = request.app.state.settings
        state = readiness(database, _broker_check(request), datetime.now(UTC), settings)
        body = {"status": "ready" if state.ready else "not ready", **state.to_dict()}
        return JSONResponse(body, status_code=200 if state.ready else 503, headers=NO_STORE)

    @router.get("/health")
    def health(request: Request) -> JSONResponse:
        """`{"database": "ok"|error, "broker": "ok"|error, "workers": n}`; 503 when the database is down."""
        database: Database = request.app.state.database
        settings: Settings = request.app.state.settings
        state = readiness(database, _broker_check(request), datetime.now(UTC), settings)
        return JSONResponse(state.to_dict(), status_code=200 if state.database.ok else 503, headers=NO_STORE)

    return router


def metrics_router() -> APIRouter:
    router = APIRouter()

    @router.get(METRICS_PATH, include_in_schema=False)
    def metrics(request: Request) -> Response:
        database: Database = request.app.state.database
        settings: Settings = request.app.state.settings
        body, content_type = exposition(state_registry(database, settings))
        return Response(body, media_type=content_type, headers=NO_STORE)

    return router
