"""/api/v1/benchmark: public facts only (sessions, tracks, rules); hidden ground truth never leaves."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from app.benchmarks import views
from app.benchmarks.schemas import BenchmarkRead
from app.core.deps import SessionDep
from app.core.http import public_json

router = APIRouter(tags=["benchmark"])


def benchmark_read(db: SessionDep) -> BenchmarkRead:
    """The benchmark's public facts as the API shows them (the pages render the same)."""
    return BenchmarkRead.model_validate(views.benchmark_facts(db), from_attributes=True)


@router.get("/benchmark", response_model=BenchmarkRead)
def read_benchmark(request: Request, db: SessionDep) -> Response:
    """Locations, sessions (public facts only), tracks and rules; the same for every reader."""
    return public_json(request, lambda: benchmark_read(db), public=True)
