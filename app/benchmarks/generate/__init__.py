"""The DRIVE-like benchmark generator (`drivebench dataset generate`), see `generator`."""

from app.benchmarks.generate.generator import GenerationReport, generate_benchmark, simulate_session
from app.benchmarks.generate.presets import PRESETS, BenchmarkPlan, plan_benchmark

__all__ = [
    "PRESETS",
    "BenchmarkPlan",
    "GenerationReport",
    "generate_benchmark",
    "plan_benchmark",
    "simulate_session",
]
