"""Ranking (DESIGN §5): complete entries before incomplete ones, then by the track's ranking metric
in its direction (entries without a value last), ties to the earlier submission (then lower id).

Columns, their labels, units and directions, and the per-session ranking metric come from the
metric registry (`app.benchmarks.metrics`), which also says where scoring stores each value.

Reads are precomputed (DESIGN §2): the ranked rows are kept by `app.submissions.standings` in the
transaction that writes results, so a board is one indexed, paginated query (`limit` entries from
rank `offset + 1`, with the `total`), whatever the number of entries.

Versions (DESIGN §6: re-scoring keeps history, pages show where a number comes from): each entry is
ranked on its results for the benchmark's current ground-truth version and the running scorer
version when they exist, otherwise on its most recent results. So a re-score (`drivebench rescore`,
which puts entries back in `queued`) never blanks the board: an entry keeps its last numbers until
the new ones land. Every entry says which `gt_version` / `scorer_version` its numbers are for and
whether they are the current ones (`current_versions`); `rescoring` says a new run is pending. The
tie-breaker is the submission's upload time, which a re-score does not change.

A board can be shown in another order (`sort`: rank, method, setting, runtime, date or any of its
column keys; `order`: asc or desc, by default better first for a metric, newest first for the date,
ascending otherwise). The database sorts and cuts the page; entries without a value come last in
either order, ties keep the rank order, and every entry keeps its rank on the board.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy.orm import Session

from app.benchmarks import service as benchmarks
from app.benchmarks.exceptions import TrackNotFound
from app.benchmarks.kinds import TrackKind
from app.benchmarks.metrics import COLUMNS, METRICS, SESSION_COLUMNS, TRACKS, Column
from app.benchmarks.naming import pair_label
from app.benchmarks.repository import BenchmarkRepository
from app.leaderboard.exceptions import BadBoardQuery
from app.leaderboard.repository import FIXED_SORTS, BoardQuery, BoardSort, LeaderboardRepository
from app.models import ACTIVE_STATUSES, User, utcnow
from app.models.leaderboard import LeaderboardEntry, LeaderboardSessionEntry
from app.scoring import SCORER_VERSION
from app.scoring.bootstrap import intervals_overlap

ACTIVE_VALUES = frozenset(s.value for s in ACTIVE_STATUSES)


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


ORDERS = ("asc", "desc")


def default_order(sort: str, columns: tuple[Column, ...]) -> str:
    """Better first for a metric; newest first for the date; ascending (rank, name, fastest) otherwise."""
    for column in columns:
        if column.key == sort:
            return "desc" if column.higher_is_better else "asc"
    return "desc" if sort == "date" else "asc"


def board_sort(
    sort: str | None, order: str | None, columns: tuple[Column, ...], *, board: str
) -> tuple[str, str]:
    """The (sort, order) a board of `columns` is shown in; a value it cannot be sorted by raises
    `BadBoardQuery` naming it and listing the allowed ones."""
    sort = sort or "rank"
    allowed = [*FIXED_SORTS, *(c.key for c in columns)]
    if sort not in allowed:
        raise BadBoardQuery(f"sort={sort!r} is not a column of {board} (allowed: {', '.join(allowed)})")
    order = order or default_order(sort, columns)
    if order not in ORDERS:
        raise BadBoardQuery(f"order={order!r} is not an order (allowed: {', '.join(ORDERS)})")
    return sort, order


def _board_sort(sort: str, order: str) -> BoardSort:
    return BoardSort(sort, descending=order == "desc")


def leaderboard(
    db: Session,
    track_name: str,
    *,
    viewer: User | None = None,
    setting: str | None = None,
    include_mine: bool = False,
    now: datetime | None = None,
    limit: int | None = None,
    offset: int = 0,
    sort: str | None = None,
    order: str | None = None,
) -> dict[str, Any]:
    """One page (`limit` entries from place `offset + 1` in `sort`/`order`, rank order by default;
    every entry when `limit` is None) of the ranked board of a track (module docstring): track
    facts, columns, `total`, the order shown and the entries."""
    now = now or utcnow()
    track = benchmarks.get_track(db, track_name)
    kind = TrackKind(track.kind)
    sort, order = board_sort(sort, order, COLUMNS[kind], board=f"track {track.name!r}")
    spec = benchmarks.track_spec(track)
    version = BenchmarkRepository(db).current_gt_version(track.benchmark_id)
    query = BoardQuery(
        track.id,
        now,
        setting=setting,
        include_private_of=viewer.id if (include_mine and viewer is not None) else None,
    )
    repo = LeaderboardRepository(db)
    rows = repo.page(query, limit=limit, offset=offset, sort=_board_sort(sort, order))
    current_id = version.id if version is not None else None
    scored = BenchmarkRepository(db).track_session_names(track.id)
    entries = [
        {
            **_entry(row[0], row, rank, viewer, current_id),
            **_confidence(row[0], row.above_ci_low, row.above_ci_high),
        }
        for row, rank in rows
    ]
    return {
        "track": track.name,
        "kind": kind.value,
        "title": track.title,
        "rank_by": spec.rank_by,
        "higher_is_better": spec.higher_is_better,
        "gt_version": version.number if version is not None else None,
        "scorer_version": SCORER_VERSION,
        "columns": column_reads(COLUMNS[kind]),
        "sessions": [_board_session(name, mapping) for name, mapping in scored],
        "total": _total(repo, query, len(rows), limit, offset),
        "offset": offset,
        "limit": limit,
        "sort": sort,
        "order": order,
        "entries": entries,
    }


LEADING_CURVES = 5


def robustness_curves(
    db: Session,
    track_name: str,
    *,
    viewer: User | None = None,
    setting: str | None = None,
    include_mine: bool = False,
    now: datetime | None = None,
    leading: int = LEADING_CURVES,
) -> dict[str, Any] | None:
    """The robustness curves of a mapping track's `leading` entries ranked first among those the
    reader sees (DESIGN §5: the fraction of sessions under each ATE threshold, and its area), from
    the read model in one query; None for a track of another kind."""
    track = benchmarks.get_track(db, track_name)
    if TrackKind(track.kind) is not TrackKind.MAPPING:
        return None
    query = BoardQuery(
        track.id,
        now or utcnow(),
        setting=setting,
        include_private_of=viewer.id if (include_mine and viewer is not None) else None,
    )
    rows = LeaderboardRepository(db).page(query, limit=leading, offset=0)
    curves = []
    for row, rank in rows:
        curve = row[0].robustness_curve
        if not curve:
            continue
        curves.append(
            {
                "rank": rank,
                "submission_id": row.submission_id,
                "method_name": row.method_name,
                "thresholds_m": list(curve["ate_thresholds_m"]),
                "fraction_below": list(curve["fraction_below"]),
                "auc": curve.get("auc"),
            }
        )
    return {"thresholds_m": list(benchmarks.track_spec(track).ate_thresholds_m), "curves": curves}


def _board_session(name: str, mapping_session: str | None) -> dict[str, Any]:
    """A session the track scores, with its per-session board: for place recognition, the
    (mapping, test) pair (`label`: "mapping → test")."""
    return {"name": name, "mapping_session": mapping_session, "label": pair_label(name, mapping_session)}


def leaderboard_settings(db: Session, track_name: str, *, now: datetime | None = None) -> list[str]:
    """The settings of a track's published entries (the choices of its setting filter), sorted."""
    track = benchmarks.get_track(db, track_name)
    return LeaderboardRepository(db).settings(BoardQuery(track.id, now or utcnow()))


def _total(
    repo: LeaderboardRepository, query: BoardQuery, n_rows: int, limit: int | None, offset: int
) -> int:
    """Entries on the whole board; counted only when this page does not already tell."""
    if limit is None or (offset == 0 and n_rows < limit):
        return offset + n_rows
    return repo.count(query)


def _entry(
    entry: LeaderboardEntry, row: Any, rank: int, viewer: User | None, current_gt_version_id: int | None
) -> dict[str, Any]:
    """One board row as the API shows it; the owner's name is hidden on anonymous entries, except
    from the owner and admins."""
    show_owner = not row.anonymous or (viewer is not None and (viewer.is_admin or viewer.id == row.user_id))
    return {
        "rank": rank,
        "submission_id": row.submission_id,
        "method_id": row.method_id,
        "method_name": row.method_name,
        # An anonymous entry links no method page, paper or code: they would name its authors.
        "paper_url": row.paper_url if not row.anonymous else "",
        "code_url": row.code_url if not row.anonymous else "",
        "owner": row.owner if show_owner else None,
        "setting": row.setting,
        "runtime_s": row.runtime_s,
        "hardware": row.hardware,
        "metrics": dict(entry.columns),
        "rank_value": entry.rank_value,
        "complete": not entry.incomplete,
        "sessions": entry.n_sessions,
        "failed_sessions": entry.n_failed,
        "published": row.published,
        "anonymous": row.anonymous,
        "is_baseline": row.is_baseline,
        "verified": row.verified,
        "created_at": entry.created_at,
        "status": row.status,
        "gt_version": row.gt_number,
        "scorer_version": entry.scorer_version,
        "current_versions": entry.gt_version_id == current_gt_version_id
        and entry.scorer_version == SCORER_VERSION,
        "rescoring": row.status in ACTIVE_VALUES,
    }


def _confidence(entry: LeaderboardEntry, above_low: float | None, above_high: float | None) -> dict[str, Any]:
    """The entry's rank interval and whether it overlaps the interval of the entry ranked directly
    above it (`tied_with_above`; False when either has no interval)."""
    return {
        "ci_low": entry.ci_low,
        "ci_high": entry.ci_high,
        "ci_note": entry.ci_note,
        "tied_with_above": intervals_overlap(entry.ci_low, entry.ci_high, above_low, above_high),
    }


# The per-session boards rank one session: a bootstrap over one session has nothing to resample.
_NO_SESSION_INTERVAL = {
    "ci_low": None,
    "ci_high": None,
    "ci_note": "a per-session board ranks one session: no interval",
    "tied_with_above": False,
}


def session_leaderboard(
    db: Session,
    track_name: str,
    session_name: str,
    *,
    viewer: User | None = None,
    now: datetime | None = None,
    limit: int | None = None,
    offset: int = 0,
    sort: str | None = None,
    order: str | None = None,
) -> dict[str, Any]:
    """One session's ranking within a track: the published entries ordered by that session's own
    metric (odometry: drift t_err; mapping: ATE RMSE; place recognition: N_tp/L), sessions the
    scorer could not score last. Paginated and sortable like `leaderboard`."""
    now = now or utcnow()
    track = benchmarks.get_track(db, track_name)
    kind = TrackKind(track.kind)
    board = f"track {track.name!r}, session {session_name!r}"
    sort, order = board_sort(sort, order, SESSION_COLUMNS[kind], board=board)
    spec = benchmarks.track_spec(track)
    scored = BenchmarkRepository(db).track_entries(track.id)
    scored_entry = next((e for e in scored if e.session.name == session_name), None)
    if scored_entry is None:
        raise TrackNotFound(f"track {track_name!r} does not score a session {session_name!r}")
    session = scored_entry.session
    mapping_name = scored_entry.mapping_session.name if scored_entry.mapping_session is not None else None
    version = BenchmarkRepository(db).current_gt_version(track.benchmark_id)
    current_id = version.id if version is not None else None
    query = BoardQuery(track.id, now)
    repo = LeaderboardRepository(db)
    rows = repo.session_page(query, session.id, limit=limit, offset=offset, sort=_board_sort(sort, order))
    rank_key = TRACKS[kind].session_rank_key(spec.rank_by)
    entries = []
    for row, rank in rows:
        session_entry: LeaderboardSessionEntry = row[0]
        entries.append(
            {
                **_entry(row[1], row, rank, viewer, current_id),
                **_NO_SESSION_INTERVAL,
                "metrics": dict(session_entry.columns),
                "rank_value": session_entry.rank_value,
                "complete": not session_entry.incomplete,
                "error": session_entry.error,
            }
        )
    return {
        "track": track.name,
        "kind": kind.value,
        "title": track.title,
        "gt_version": version.number if version is not None else None,
        "scorer_version": SCORER_VERSION,
        "session": session.name,
        "mapping_session": mapping_name,
        "label": pair_label(session.name, mapping_name),
        "rank_by": rank_key,
        "higher_is_better": METRICS[rank_key].higher_is_better,
        "columns": column_reads(SESSION_COLUMNS[kind]),
        "total": _total(repo, query, len(rows), limit, offset),
        "offset": offset,
        "limit": limit,
        "sort": sort,
        "order": order,
        "entries": entries,
    }
