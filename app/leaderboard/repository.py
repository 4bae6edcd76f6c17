"""The ranking queries: published, visible entries of a track, read from the precomputed read model
(`app.models.leaderboard`, kept by `app.submissions.standings`), one page at a time.

In rank order a page is an index range. Ordered by another column (`BoardSort`), the database still
numbers the visible entries in rank order (`row_number()` over the rank key, a window both SQLite and
PostgreSQL run) and sorts by the column, entries without a value last in either order, ties by rank;
so every row carries its rank on the board, whatever the order shown."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import ColumnElement, case, collate, func, or_, select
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


FIXED_SORTS = ("rank", "method", "setting", "runtime", "date")
"""Orders a board can be shown in besides the track's metric columns (their keys)."""


@dataclass(frozen=True)
class BoardSort:
    """Show the board ordered by `key` (a `FIXED_SORTS` name or a metric column key; the caller has
    checked it against the track's columns), descending when `descending`."""

    key: str
    descending: bool = False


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

    def page(
        self, q: BoardQuery, *, limit: int | None, offset: int, sort: BoardSort | None = None
    ) -> list[tuple[Any, int]]:
        """(board row, rank): rows are (LeaderboardEntry, gt version number, *_ROW_COLUMNS,
        above_ci_low, above_ci_high — the last two from `_above_columns`), in rank order or in
        `sort`'s order (module docstring)."""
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
        return self._ordered(self._visible(query, q), LeaderboardEntry, sort, limit=limit, offset=offset)

    def session_page(
        self,
        q: BoardQuery,
        session_id: int,
        *,
        limit: int | None,
        offset: int,
        sort: BoardSort | None = None,
    ) -> list[tuple[Any, int]]:
        """(board row, rank) of one session's board: rows are (LeaderboardSessionEntry,
        LeaderboardEntry, gt version number, *_ROW_COLUMNS), in the session's rank order or in
        `sort`'s order."""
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
        return self._ordered(
            self._visible(query, q), LeaderboardSessionEntry, sort, limit=limit, offset=offset
        )

    def settings(self, q: BoardQuery) -> list[str]:
        """The distinct non-empty settings among the entries `q`'s reader sees (ignoring
        `q.setting`), sorted: the choices of a board's setting filter."""
        query = (
            select(Method.setting)
            .select_from(LeaderboardEntry)
            .join(Submission, Submission.id == LeaderboardEntry.submission_id)
            .where(LeaderboardEntry.track_id == q.track_id, Method.setting != "")
        )
        unfiltered = BoardQuery(q.track_id, q.now, include_private_of=q.include_private_of)
        query = self._visible(query, unfiltered).distinct()
        return sorted(self.db.scalars(query))

    def _ordered(
        self,
        query: Any,
        table: type[LeaderboardEntry] | type[LeaderboardSessionEntry],
        sort: BoardSort | None,
        *,
        limit: int | None,
        offset: int,
    ) -> list[tuple[Any, int]]:
        """(row, its rank on the board) for one page of `query` in rank or `sort` order."""
        rank_order = table.rank_order()
        if sort is None or sort == BoardSort("rank"):
            # An index range of the rank index: the rank is the position.
            rows = self.db.execute(query.order_by(*rank_order).offset(offset).limit(limit)).all()
            return [(row, rank) for rank, row in enumerate(rows, start=offset + 1)]
        rank = func.row_number().over(order_by=rank_order).label("rank")
        query = query.add_columns(rank)
        if sort.key == "rank":
            query = query.order_by(rank.desc() if sort.descending else rank)
        else:
            value, missing = self._sort_value(table, sort.key)
            query = query.order_by(missing, value.desc() if sort.descending else value, rank)
        return [(row, row.rank) for row in self.db.execute(query.offset(offset).limit(limit))]

    def _sort_value(
        self, table: type[LeaderboardEntry] | type[LeaderboardSessionEntry], key: str
    ) -> tuple[ColumnElement[Any], ColumnElement[int]]:
        """(the value to order by, 1 when the entry has none else 0) of a sortable column."""
        if key in ("method", "setting"):
            text = Method.name if key == "method" else Method.setting
            # Case-insensitive, in code-point order on both backends (PostgreSQL's default
            # collation would order by the locale, SQLite's by bytes).
            lowered: ColumnElement[Any] = func.lower(text)
            if self.db.get_bind().dialect.name == "postgresql":
                lowered = collate(lowered, "C")
            return lowered, case((or_(text.is_(None), text == ""), 1), else_=0)
        value: ColumnElement[Any]
        if key == "runtime":
            value = Method.runtime_s.expression
        elif key == "date":
            value = table.created_at.expression
        else:
            # A metric column: a number in the row's JSON `columns` (null or absent: no value).
            value = table.columns[key].as_float()
        return value, case((value.is_(None), 1), else_=0)

    def places_of_method(self, method_id: int, now: datetime) -> Sequence[Any]:
        """The public board places of a method's entries, in one statement: rows (LeaderboardEntry,
        rank, total, track name, gt version number) ordered by track and rank. `rank` counts the
        entries every reader sees (published, not hidden, unexpired, in a ranked status) on the
        track's whole board, in the board's order; anonymous entries of the method are left out
        (naming their method would unmask them)."""
        ordering = LeaderboardEntry.rank_order()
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
