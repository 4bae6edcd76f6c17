"""API schemas of leaderboards."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel


class ColumnRead(BaseModel):
    """A board column as the metric registry (`app.benchmarks.metrics`) declares it."""

    key: str
    label: str
    unit: str
    higher_is_better: bool
    better: Literal["lower", "higher"]


class LeaderboardEntry(BaseModel):
    rank: int
    submission_id: int
    method_name: str
    owner: str | None
    setting: str
    runtime_s: float | None
    hardware: str
    metrics: dict[str, Any]
    rank_value: float | None
    complete: bool
    sessions: int
    failed_sessions: int
    published: bool
    anonymous: bool
    is_baseline: bool
    verified: bool
    created_at: datetime
    error: str | None = None
    # Where the numbers come from (DESIGN §6): the versions of the results this entry is ranked on,
    # whether they are the benchmark's current ones, and whether a re-score is pending or running.
    status: str = "scored"
    gt_version: int | None = None
    scorer_version: str | None = None
    current_versions: bool = True
    rescoring: bool = False


class LeaderboardRead(BaseModel):
    track: str
    kind: str
    title: str
    rank_by: str
    higher_is_better: bool
    gt_version: int | None
    scorer_version: str
    columns: list[ColumnRead]
    # The page: `entries` are ranks offset+1 ... offset+len(entries) of `total` visible entries.
    total: int
    offset: int = 0
    limit: int | None = None
    # The order shown: a column (`rank`, `method`, `setting`, `runtime`, `date` or a column key), asc
    # or desc; each entry's `rank` is its place in the ranking whatever the order.
    sort: str = "rank"
    order: Literal["asc", "desc"] = "asc"
    entries: list[LeaderboardEntry]


class SessionLeaderboardRead(LeaderboardRead):
    session: str
