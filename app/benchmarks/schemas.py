"""API schemas of the benchmark's public facts (never hidden ground truth)."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel


class SessionRead(BaseModel):
    name: str
    location: str
    split: str
    role: str
    start_time: str | None
    groundtruth_public: bool
    n_frames: int
    duration_s: float
    length_m: float


class TrackRead(BaseModel):
    name: str
    kind: str
    title: str
    description: str
    rank_by: str
    higher_is_better: bool
    sessions: list[str]
    pairs: list[tuple[str, str]] | None
    protocol: dict[str, Any]
    rules: dict[str, Any]


class BenchmarkRead(BaseModel):
    name: str
    version: str
    description: str
    locations: list[dict[str, Any]]
    sessions: list[SessionRead]
    tracks: list[TrackRead]
    rules: dict[str, Any]
    gt_version: int | None
    gt_updated_at: datetime | None
    scorer_version: str
