"""A generated demo benchmark shared by the benchmark tests (generated once per test session)."""

from __future__ import annotations

import pytest

from app.benchmarks.folder import BenchmarkFolder, read_benchmark
from app.benchmarks.generate import generate_benchmark

DEMO_SEED = 7


@pytest.fixture(scope="session")
def demo(tmp_path_factory: pytest.TempPathFactory) -> BenchmarkFolder:
    """The demo preset for seed 7 (tests must not modify it)."""
    out = tmp_path_factory.mktemp("demo") / "bench"
    generate_benchmark(out, "demo", DEMO_SEED)
    return read_benchmark(out)
