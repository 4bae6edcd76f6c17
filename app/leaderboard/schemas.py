"""API schemas of leaderboards."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field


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
    method_id: int
    method_name: str
    paper_url: str = ""
    code_url: str = ""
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
    # Rank confidence (DESIGN §7, defined on /metrics): the ranking metric's bootstrap interval.
    ci_low: float | None = Field(
        None,
        description="2.5th percentile of the ranking metric over 2000 bootstrap resamples of the "
        "entry's sessions (fixed seed); null when there is no interval (see ci_note)",
    )
    ci_high: float | None = Field(
        None, description="97.5th percentile of the same resamples; null when there is no interval"
    )
    ci_note: str | None = Field(
        None, description="why the entry has no interval (one session, undefined in some resamples)"
    )
    tied_with_above: bool = Field(
        False,
        description="statistically tied: this entry's interval overlaps the interval of the entry "
        "ranked directly above it on this board (false when either has no interval)",
    )


class BoardSessionRead(BaseModel):
    """A session the track scores (its per-session board is `.../sessions/{name}`)."""

    name: str
    mapping_session: str | None = Field(
        None,
        description="place recognition: the mapping session that this test session is localized against",
    )
    label: str = Field(description='how pages name it: "mapping → test" for place recognition, else the name')


class LeaderboardRead(BaseModel):
    track: str
    kind: str
    title: str
    rank_by: str
    higher_is_better: bool
    gt_version: int | None
    scorer_version: str
    columns: list[ColumnRead]
    sessions: list[BoardSessionRead] = []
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
    mapping_session: str | None = Field(
        None, description="place recognition: the mapping session of this (mapping, test) pair"
    )
    label: str = Field("", description='"mapping → test" for place recognition, else the session name')
