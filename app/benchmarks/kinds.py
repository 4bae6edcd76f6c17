"""The kinds of track (DESIGN §5), in a module of their own so that the metric registry
(`app.benchmarks.metrics`) and the benchmark.yaml schema can both use them without importing each
other, and the CLI client can use the registry without loading the schema's libraries."""

from __future__ import annotations

from enum import StrEnum


class TrackKind(StrEnum):
    ODOMETRY = "odometry"
    MAPPING = "mapping"
    PLACE_RECOGNITION = "place-recognition"
