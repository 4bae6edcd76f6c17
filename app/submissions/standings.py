"""The leaderboard's read model, kept in step with the results (`app.models.leaderboard`).

Each submission with results has one `LeaderboardEntry` (and one `LeaderboardSessionEntry` per
session of its track) that records which aggregate it is ranked on — its results for the current
ground-truth version and the running scorer version when they exist, otherwise its most recent ones
— with the ordering key, the flat column values and the rank confidence of the ranking metric
(`app.submissions.confidence`, computed here from the session results, never at read time). The
choice changes only when results are written or deleted (scoring, re-scoring) or when the versions
change (a new ground truth is loaded, a new scorer version runs): `refresh_submission` runs in the
transaction that writes results, and `ensure_current` rebuilds the boards whose versions moved (at
API start-up, after `dataset load`, before `rescore`). Visibility (published, hidden, status,
expiry) and the method's metadata are read through joins, so those changes need no refresh. Nothing
here commits.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import and_, delete, insert, select
from sqlalchemy.orm import Session

from app.benchmarks import service as benchmarks
from app.benchmarks.kinds import TrackKind
from app.benchmarks.metrics import COLUMNS, METRICS, ROBUSTNESS, SESSION_COLUMNS, TRACKS
from app.benchmarks.repository import BenchmarkRepository
from app.models import AggregateResult, SessionResult, Submission, Track
from app.models.leaderboard import LeaderboardBasis, LeaderboardEntry, LeaderboardSessionEntry
from app.scoring import SCORER_VERSION
from app.submissions import confidence
from app.submissions.repository import shown_aggregates

# Rows per IN (...) list: far below SQLite's bound-parameter limit.
CHUNK = 500


@dataclass(frozen=True)
class Ordering:
    """(missing, sort_value): ascending order puts the best value first and missing values last."""

    missing: int
    sort_value: float


def ordering(value: float | None, higher_is_better: bool) -> Ordering:
    if value is None:
        return Ordering(1, 0.0)
    return Ordering(0, -value if higher_is_better else value)


def _chunks(ids: Sequence[int]) -> Iterable[list[int]]:
    for start in range(0, len(ids), CHUNK):
        yield list(ids[start : start + CHUNK])


def _current_gt_version_id(db: Session, track: Track) -> int | None:
    version = BenchmarkRepository(db).current_gt_version(track.benchmark_id)
    return version.id if version is not None else None


def _chosen(
    db: Session, track: Track, gt_version_id: int | None, submission_ids: Sequence[int] | None
) -> list[tuple[AggregateResult, Any]]:
    """(aggregate, submission created_at) of the aggregate each submission is ranked on."""
    current = and_(
        AggregateResult.gt_version_id == gt_version_id, AggregateResult.scorer_version == SCORER_VERSION
    )
    where = [Submission.track_id == track.id]
    if submission_ids is not None:
        where.append(Submission.id.in_(list(submission_ids)))
    sub = shown_aggregates(current, *where)
    rows = db.execute(
        select(AggregateResult, Submission.created_at)
        .join(sub, sub.c.aggregate_id == AggregateResult.id)
        .join(Submission, Submission.id == AggregateResult.submission_id)
    ).all()
    return [(row[0], row[1]) for row in rows]


def _session_results(db: Session, chosen: list[tuple[AggregateResult, Any]]) -> dict[int, dict[int, Any]]:
    """submission id -> session id -> the session result with its ranked aggregate's versions."""
    versions = {a.submission_id: (a.gt_version_id, a.scorer_version) for a, _ in chosen}
    out: dict[int, dict[int, Any]] = {}
    for ids in _chunks(list(versions)):
        rows = db.execute(
            select(
                SessionResult.submission_id,
                SessionResult.session_id,
                SessionResult.gt_version_id,
                SessionResult.scorer_version,
                SessionResult.ok,
                SessionResult.error,
                SessionResult.metrics,
            ).where(SessionResult.submission_id.in_(ids))
        ).all()
        for row in rows:
            if versions[row.submission_id] == (row.gt_version_id, row.scorer_version):
                out.setdefault(row.submission_id, {})[row.session_id] = row
    return out


def _write(db: Session, track: Track, chosen: list[tuple[AggregateResult, Any]]) -> None:
    if not chosen:
        return
    kind = TrackKind(track.kind)
    spec = benchmarks.track_spec(track)
    higher = spec.higher_is_better
    session_ids = [e.session_id for e in BenchmarkRepository(db).track_entries(track.id)]
    results = _session_results(db, chosen)
    intervals = confidence.rank_intervals(
        spec.rank_by,
        [_ok_results(results.get(aggregate.submission_id, {}), session_ids) for aggregate, _ in chosen],
    )
    entries = []
    for (aggregate, created_at), interval in zip(chosen, intervals, strict=True):
        order = ordering(aggregate.rank_value, higher)
        entries.append(
            {
                "submission_id": aggregate.submission_id,
                "track_id": track.id,
                "aggregate_id": aggregate.id,
                "gt_version_id": aggregate.gt_version_id,
                "scorer_version": aggregate.scorer_version,
                "incomplete": not aggregate.complete,
                "missing": order.missing,
                "sort_value": order.sort_value,
                "rank_value": aggregate.rank_value,
                "created_at": created_at,
                "n_sessions": aggregate.n_sessions,
                "n_failed": aggregate.n_failed,
                "columns": {c.key: c.value(aggregate.metrics) for c in COLUMNS[kind]},
                "ci_low": interval.low,
                "ci_high": interval.high,
                "ci_note": interval.note,
                "robustness_curve": _robustness(kind, aggregate.metrics),
            }
        )
    for start in range(0, len(entries), CHUNK * 4):
        db.execute(insert(LeaderboardEntry), entries[start : start + CHUNK * 4])

    columns = SESSION_COLUMNS[kind]
    rank_key = TRACKS[kind].session_rank_key(spec.rank_by)
    session_higher = METRICS[rank_key].higher_is_better
    rows = []
    for aggregate, created_at in chosen:
        per_session = results.get(aggregate.submission_id, {})
        for session_id in session_ids:
            result = per_session.get(session_id)
            values = {c.key: c.value(result.metrics if result is not None else None) for c in columns}
            value = values[rank_key]
            order = ordering(value, session_higher)
            rows.append(
                {
                    "submission_id": aggregate.submission_id,
                    "session_id": session_id,
                    "track_id": track.id,
                    "incomplete": not (result is not None and result.ok),
                    "missing": order.missing,
                    "sort_value": order.sort_value,
                    "rank_value": value,
                    "created_at": created_at,
                    "error": result.error if result is not None else "no result",
                    "columns": values,
                }
            )
    for start in range(0, len(rows), CHUNK * 4):
        db.execute(insert(LeaderboardSessionEntry), rows[start : start + CHUNK * 4])


def _ok_results(per_session: dict[int, Any], session_ids: list[int]) -> list[dict[str, Any] | None]:
    """The entry's result per session of the track, in track order (None: failed or missing)."""
    rows = [per_session.get(session_id) for session_id in session_ids]
    return [row.metrics if row is not None and row.ok else None for row in rows]


def _robustness(kind: TrackKind, metrics: dict[str, Any]) -> dict[str, Any] | None:
    """A mapping entry's robustness curve (thresholds and fractions), for the board's figure."""
    if kind is not TrackKind.MAPPING:
        return None
    curve = metrics.get(ROBUSTNESS)
    return dict(curve) if isinstance(curve, dict) else None


def _delete(db: Session, submission_ids: Sequence[int]) -> None:
    for ids in _chunks(list(submission_ids)):
        db.execute(delete(LeaderboardSessionEntry).where(LeaderboardSessionEntry.submission_id.in_(ids)))
        db.execute(delete(LeaderboardEntry).where(LeaderboardEntry.submission_id.in_(ids)))


def refresh_submission(db: Session, submission: Submission) -> None:
    """Re-derive one submission's rows from its results (call after writing or deleting them)."""
    db.flush()
    track = submission.track
    _delete(db, [submission.id])
    _write(db, track, _chosen(db, track, _current_gt_version_id(db, track), [submission.id]))


def rebuild_track(db: Session, track: Track) -> int:
    """Re-derive every row of a track against the current versions; returns the number of entries."""
    db.flush()
    gt_version_id = _current_gt_version_id(db, track)
    db.execute(delete(LeaderboardSessionEntry).where(LeaderboardSessionEntry.track_id == track.id))
    db.execute(delete(LeaderboardEntry).where(LeaderboardEntry.track_id == track.id))
    chosen = _chosen(db, track, gt_version_id, None)
    _write(db, track, chosen)
    basis = db.get(LeaderboardBasis, track.id)
    if basis is None:
        db.add(
            LeaderboardBasis(track_id=track.id, gt_version_id=gt_version_id, scorer_version=SCORER_VERSION)
        )
    else:
        basis.gt_version_id = gt_version_id
        basis.scorer_version = SCORER_VERSION
    db.flush()
    return len(chosen)


def stale_tracks(db: Session) -> list[Track]:
    """Tracks whose rows were chosen against other versions than the current ones (or never built)."""
    tracks = db.scalars(select(Track).order_by(Track.id)).all()
    bases = {b.track_id: b for b in db.scalars(select(LeaderboardBasis)).all()}
    stale = []
    for track in tracks:
        basis = bases.get(track.id)
        if (
            basis is None
            or basis.scorer_version != SCORER_VERSION
            or basis.gt_version_id != _current_gt_version_id(db, track)
        ):
            stale.append(track)
    return stale


def ensure_current(db: Session) -> list[str]:
    """Rebuild every stale board; returns the names of the tracks rebuilt."""
    rebuilt = []
    for track in stale_tracks(db):
        rebuild_track(db, track)
        rebuilt.append(track.name)
    return rebuilt
