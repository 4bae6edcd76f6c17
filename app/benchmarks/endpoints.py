"""/api/v1/benchmark: public facts only (sessions, tracks, rules); hidden ground truth never leaves."""

from __future__ import annotations

from fastapi import APIRouter

from app.benchmarks import views
from app.benchmarks.schemas import BenchmarkRead
from app.core.deps import SessionDep

router = APIRouter(tags=["benchmark"])


@router.get("/benchmark", response_model=BenchmarkRead)
def read_benchmark(db: SessionDep) -> BenchmarkRead:
    return BenchmarkRead.model_validate(views.benchmark_facts(db), from_attributes=True)
