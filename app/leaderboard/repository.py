"""The ranking queries: published, visible entries of a track, read from the precomputed read model
(`app.models.leaderboard`, kept by `app.submissions.standings`) in rank order, one page at a time."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import ColumnElement, func, or_, select
from sqlalchemy.orm import Session

from app.models import (
    RANKED_STATUSES,
    GroundTruthVersion,
    Method,
    Submission,
    Track,
    User,
)
from app.models.leaderboard import LeaderboardEntry, LeaderboardSessionEntry

# The columns a board row needs from the joined tables (never the submission's manifest or metrics).
_ROW_COLUMNS = (
    Submission.id.label("submission_id"),
    Submission.status,
    Submission.published,
    Submission.anonymous,
    Submission.is_baseline,
    Submission.verified,
    Submission.user_id,
    Method.id.label("method_id"),
    Method.name.label("method_name"),
    Method.paper_url,
    Method.code_url,
    Method.setting,
    Method.runtime_s,
    Method.hardware,
    User.name.label("owner"),
)


def _above_columns() -> tuple[Any, ...]:
    """The rank interval of the entry ranked directly above each row (NULL for the first), among
    the entries the reader sees: a window over rank order, computed before OFFSET/LIMIT and
    independent of the page's own ORDER BY, so it is right on every page and in every sort order."""
    order = LeaderboardEntry.rank_order()
    return (
        func.lag(LeaderboardEntry.ci_low).over(order_by=order).label("above_ci_low"),
        func.lag(LeaderboardEntry.ci_high).over(order_by=order).label("above_ci_high"),
    )


@dataclass(frozen=True)
class BoardQuery:
    """Which entries of a track a reader sees: published ones (plus every one of
    `include_private_of`), not hidden, unexpired, in a ranked status, optionally of one setting."""

    track_id: int
    now: datetime
    setting: str | None = None
    include_private_of: int | None = None


class LeaderboardRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def _visible(self, query: Any, q: BoardQuery) -> Any:
        """`query` (over submissions) restricted to the entries `q`'s reader sees."""
        visible: ColumnElement[bool] = Submission.published.is_(True)
        if q.include_private_of is not None:
            visible = or_(visible, Submission.user_id == q.include_private_of)
        query = query.join(Method, Method.id == Submission.method_id).where(
            Submission.status.in_([s.value for s in RANKED_STATUSES]),
            Submission.hidden.is_(False),
            visible,
            or_(Submission.expires_at.is_(None), Submission.expires_at > q.now),
        )
        if q.setting:
            query = query.where(Method.setting == q.setting)
        return query

    def count(self, q: BoardQuery) -> int:
        query = (
            select(func.count())
            .select_from(LeaderboardEntry)
            .join(Submission, Submission.id == LeaderboardEntry.submission_id)
            .where(LeaderboardEntry.track_id == q.track_id)
        )
        return int(self.db.scalar(self._visible(query, q)) or 0)

    def page(self, q: BoardQuery, *, limit: int | None, offset: int) -> Sequence[Any]:
        """Board rows in rank order: (LeaderboardEntry, gt version number, *_ROW_COLUMNS,
        above_ci_low, above_ci_high) — the last two from `_above_columns`."""
        query = (
            select(
                LeaderboardEntry,
                GroundTruthVersion.number.label("gt_number"),
                *_ROW_COLUMNS,
                *_above_columns(),
            )
            .join(Submission, Submission.id == LeaderboardEntry.submission_id)
            .join(GroundTruthVersion, GroundTruthVersion.id == LeaderboardEntry.gt_version_id)
            .join(User, User.id == Submission.user_id)
            .where(LeaderboardEntry.track_id == q.track_id)
        )
        query = self._visible(query, q).order_by(
            LeaderboardEntry.incomplete,
            LeaderboardEntry.missing,
            LeaderboardEntry.sort_value,
            LeaderboardEntry.created_at,
            LeaderboardEntry.submission_id,
        )
        rows: Sequence[Any] = self.db.execute(query.offset(offset).limit(limit)).all()
        return rows

    def session_page(
        self, q: BoardQuery, session_id: int, *, limit: int | None, offset: int
    ) -> Sequence[Any]:
        """One session's board rows in its rank order: (LeaderboardSessionEntry, LeaderboardEntry,
        gt version number, *_ROW_COLUMNS)."""
        query = (
            select(
                LeaderboardSessionEntry,
                LeaderboardEntry,
                GroundTruthVersion.number.label("gt_number"),
                *_ROW_COLUMNS,
            )
            .join(LeaderboardEntry, LeaderboardEntry.submission_id == LeaderboardSessionEntry.submission_id)
            .join(Submission, Submission.id == LeaderboardSessionEntry.submission_id)
            .join(GroundTruthVersion, GroundTruthVersion.id == LeaderboardEntry.gt_version_id)
            .join(User, User.id == Submission.user_id)
            .where(
                LeaderboardSessionEntry.track_id == q.track_id,
                LeaderboardSessionEntry.session_id == session_id,
            )
        )
        query = self._visible(query, q).order_by(
            LeaderboardSessionEntry.incomplete,
            LeaderboardSessionEntry.missing,
            LeaderboardSessionEntry.sort_value,
            LeaderboardSessionEntry.created_at,
            LeaderboardSessionEntry.submission_id,
        )
        rows: Sequence[Any] = self.db.execute(query.offset(offset).limit(limit)).all()
        return rows

    def places_of_method(self, method_id: int, now: datetime) -> Sequence[Any]:
        """The public board places of a method's entries, in one statement: rows (LeaderboardEntry,
        rank, total, track name, gt version number) ordered by track and rank. `rank` counts the
        entries every reader sees (published, not hidden, unexpired, in a ranked status) on the
        track's whole board, in the board's order; anonymous entries of the method are left out
        (naming their method would unmask them)."""
        ordering = (
            LeaderboardEntry.incomplete,
            LeaderboardEntry.missing,
            LeaderboardEntry.sort_value,
            LeaderboardEntry.created_at,
            LeaderboardEntry.submission_id,
        )
        tracks = select(Submission.track_id).where(Submission.method_id == method_id)
        board = (
            select(
                LeaderboardEntry.submission_id.label("submission_id"),
                func.row_number()
                .over(partition_by=LeaderboardEntry.track_id, order_by=ordering)
                .label("rank"),
                func.count().over(partition_by=LeaderboardEntry.track_id).label("total"),
            )
            .join(Submission, Submission.id == LeaderboardEntry.submission_id)
            .where(LeaderboardEntry.track_id.in_(tracks))
        )
        ranked = self._visible(board, BoardQuery(track_id=0, now=now)).subquery()
        query = (
            select(LeaderboardEntry, ranked.c.rank, ranked.c.total, Track.name, GroundTruthVersion.number)
            .join(ranked, ranked.c.submission_id == LeaderboardEntry.submission_id)
            .join(Submission, Submission.id == LeaderboardEntry.submission_id)
            .join(Track, Track.id == LeaderboardEntry.track_id)
            .join(GroundTruthVersion, GroundTruthVersion.id == LeaderboardEntry.gt_version_id)
            .where(Submission.method_id == method_id, Submission.anonymous.is_(False))
            .order_by(Track.name, ranked.c.rank)
        )
        rows: Sequence[Any] = self.db.execute(query).all()
        return rows
