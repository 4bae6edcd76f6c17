"""Ranking (DESIGN §5): complete entries before incomplete ones, then by the track's ranking metric
in its direction (entries without a value last), ties to the earlier submission (then lower id).

Columns, their labels, units and directions, and the per-session ranking metric come from the
metric registry (`app.benchmarks.metrics`), which also says where scoring stores each value.

Versions (DESIGN §6: re-scoring keeps history, pages show where a number comes from): each entry is
ranked on its results for the benchmark's current ground-truth version and the running scorer
version when they exist, otherwise on its most recent results. So a re-score (`drivebench rescore`,
which puts entries back in `queued`) never blanks the board: an entry keeps its last numbers until
the new ones land. Every entry says which `gt_version` / `scorer_version` its numbers are for and
whether they are the current ones (`current_versions`); `rescoring` says a new run is pending. The
tie-breaker is the submission's upload time, which a re-score does not change.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy.orm import Session

from app.benchmarks import service as benchmarks
from app.benchmarks.exceptions import TrackNotFound
from app.benchmarks.kinds import TrackKind
from app.benchmarks.metrics import COLUMNS, METRICS, RANK_METRICS, SESSION_COLUMNS, TRACKS, Column
from app.benchmarks.repository import BenchmarkRepository
from app.leaderboard.repository import LeaderboardRepository
from app.models import ACTIVE_STATUSES, User, utcnow
from app.scoring import SCORER_VERSION


def column_values(kind: TrackKind, metrics: dict[str, Any]) -> dict[str, Any]:
    """The flat values of a track's columns from an aggregate's metrics."""
    return {column.key: column.value(metrics) for column in COLUMNS[kind]}


def column_reads(columns: tuple[Column, ...]) -> list[dict[str, Any]]:
    """The API's description of a board's columns (`ColumnRead`)."""
    return [
        {
            "key": c.key,
            "label": c.label,
            "unit": c.unit,
            "higher_is_better": c.higher_is_better,
            "better": c.better.value,
        }
        for c in columns
    ]


def sort_key(
    complete: bool, value: float | None, higher_is_better: bool, created_at: datetime, submission_id: int
) -> tuple[Any, ...]:
    """Ascending key: complete first; better value first; missing value last; earlier first."""
    if value is None:
        return (not complete, 1, 0.0, created_at, submission_id)
    return (not complete, 0, -value if higher_is_better else value, created_at, submission_id)


def leaderboard(
    db: Session,
    track_name: str,
    *,
    viewer: User | None = None,
    setting: str | None = None,
    include_mine: bool = False,
    now: datetime | None = None,
) -> dict[str, Any]:
    """The ranked board of a track (module docstring): track facts, columns and entries."""
    return _leaderboard(
        db, track_name, viewer=viewer, setting=setting, include_mine=include_mine, now=now
    ).board


@dataclass(frozen=True)
class _Board:
    board: dict[str, Any]
    # submission id -> (ground-truth version id, scorer version) of the results it is ranked on
    versions: dict[int, tuple[int, str]]


def _leaderboard(
    db: Session,
    track_name: str,
    *,
    viewer: User | None,
    setting: str | None,
    include_mine: bool,
    now: datetime | None,
) -> _Board:
    now = now or utcnow()
    track = benchmarks.get_track(db, track_name)
    spec = benchmarks.track_spec(track)
    kind = TrackKind(track.kind)
    version = BenchmarkRepository(db).current_gt_version(track.benchmark_id)
    rows = (
        LeaderboardRepository(db).entries(
            track.id,
            version.id,
            SCORER_VERSION,
            now,
            setting=setting,
            include_private_of=viewer.id if (include_mine and viewer is not None) else None,
        )
        if version is not None
        else []
    )
    higher = RANK_METRICS[spec.rank_by]
    ordered = sorted(
        rows,
        key=lambda r: sort_key(r[1].complete, r[1].rank_value, higher, r[0].created_at, r[0].id),
    )
    active = {s.value for s in ACTIVE_STATUSES}
    entries = []
    for rank, (submission, aggregate, gt_version, method, owner) in enumerate(ordered, start=1):
        show_owner = not submission.anonymous or (
            viewer is not None and (viewer.is_admin or viewer.id == owner.id)
        )
        entries.append(
            {
                "rank": rank,
                "submission_id": submission.id,
                "method_name": method.name,
                "owner": owner.name if show_owner else None,
                "setting": method.setting,
                "runtime_s": method.runtime_s,
                "hardware": method.hardware,
                "metrics": column_values(kind, aggregate.metrics),
                "rank_value": aggregate.rank_value,
                "complete": aggregate.complete,
                "sessions": aggregate.n_sessions,
                "failed_sessions": aggregate.n_failed,
                "published": submission.published,
                "anonymous": submission.anonymous,
                "is_baseline": submission.is_baseline,
                "verified": submission.verified,
                "created_at": submission.created_at,
                "status": submission.status,
                "gt_version": gt_version.number,
                "scorer_version": aggregate.scorer_version,
                "current_versions": version is not None
                and aggregate.gt_version_id == version.id
                and aggregate.scorer_version == SCORER_VERSION,
                "rescoring": submission.status in active,
            }
        )
    board = {
        "track": track.name,
        "kind": kind.value,
        "title": track.title,
        "rank_by": spec.rank_by,
        "higher_is_better": higher,
        "gt_version": version.number if version is not None else None,
        "scorer_version": SCORER_VERSION,
        "columns": column_reads(COLUMNS[kind]),
        "entries": entries,
    }
    versions = {r[0].id: (r[1].gt_version_id, r[1].scorer_version) for r in rows}
    return _Board(board=board, versions=versions)


def session_leaderboard(
    db: Session,
    track_name: str,
    session_name: str,
    *,
    viewer: User | None = None,
    now: datetime | None = None,
) -> dict[str, Any]:
    """One session's ranking within a track: the entries of `leaderboard()` ordered by that session's
    own metric (odometry: drift t_err; mapping: ATE RMSE; place recognition: N_tp/L), sessions the
    scorer could not score last."""
    ranked = _leaderboard(db, track_name, viewer=viewer, setting=None, include_mine=False, now=now)
    board = ranked.board
    track = benchmarks.get_track(db, track_name)
    kind = TrackKind(track.kind)
    entries = BenchmarkRepository(db).track_entries(track.id)
    session = next((e.session for e in entries if e.session.name == session_name), None)
    if session is None:
        raise TrackNotFound(f"track {track_name!r} does not score a session {session_name!r}")
    results = LeaderboardRepository(db).session_results(ranked.versions, session.id)
    columns = SESSION_COLUMNS[kind]
    rank_key = TRACKS[kind].session_rank_key(benchmarks.track_spec(track).rank_by)
    higher = METRICS[rank_key].higher_is_better
    rows = []
    for entry in board["entries"]:
        result = results.get(entry["submission_id"])
        metrics = {c.key: c.value(result.metrics if result else None) for c in columns}
        rows.append(
            {
                **entry,
                "metrics": metrics,
                "rank_value": metrics[rank_key],
                "complete": bool(result and result.ok),
                "error": result.error if result else "no result",
            }
        )
    rows.sort(
        key=lambda r: sort_key(r["complete"], r["rank_value"], higher, r["created_at"], r["submission_id"])
    )
    for rank, row in enumerate(rows, start=1):
        row["rank"] = rank
    return {
        **board,
        "session": session.name,
        "rank_by": rank_key,
        "higher_is_better": higher,
        "columns": column_reads(columns),
        "entries": rows,
    }
