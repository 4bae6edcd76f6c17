"""The leaderboard's read model: one precomputed, indexed row per ranked entry (DESIGN §2 "Reads are
precomputed").

A row holds what ranking needs and what is costly to derive at read time: which aggregate result
the entry is ranked on (its current-version results, else its most recent ones), the ordering key
in the track's direction and the flat column values. What changes without a new result (published,
hidden, status, expiry, the method's metadata) is read through joins on the row's submission, so a
page read is one indexed, paginated query and those changes are visible at once.

Rows are written by `app.submissions.standings` in the transaction that writes results, and rebuilt
per track when the versions they were chosen against change (`LeaderboardBasis`).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Boolean, Float, ForeignKey, Index, Integer, String, Text
from sqlalchemy.orm import InstrumentedAttribute, Mapped, mapped_column

from app.models.base import Base, UTCDateTime, utcnow


class LeaderboardBasis(Base):
    """The versions a track's rows were chosen against: the current ground-truth version and the
    scorer version of the process that built them. A different pair means the rows are rebuilt."""

    __tablename__ = "leaderboard_bases"

    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"), primary_key=True)
    gt_version_id: Mapped[int | None] = mapped_column(
        ForeignKey("ground_truth_versions.id", ondelete="CASCADE")
    )
    scorer_version: Mapped[str] = mapped_column(String(32))
    built_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class _RankOrder:
    """The ordering key of a ranked row, shared by both boards' tables. Rank order is `incomplete`,
    `missing`, `sort_value`, `created_at`, `submission_id`, all ascending."""

    submission_id: Mapped[int]
    incomplete: Mapped[bool] = mapped_column(Boolean)
    # 1 when the ranking metric has no value (ranked after every value), else 0.
    missing: Mapped[int] = mapped_column(Integer)
    # The ranking metric, negated when higher is better, so that ascending order is best first.
    sort_value: Mapped[float] = mapped_column(Float)
    rank_value: Mapped[float | None] = mapped_column(Float)
    # The submission's upload time: the tie-breaker (a re-score does not change it).
    created_at: Mapped[datetime] = mapped_column(UTCDateTime)

    @classmethod
    def rank_order(cls) -> tuple[InstrumentedAttribute[Any], ...]:
        """The columns of rank order, for ORDER BY and window clauses."""
        return (cls.incomplete, cls.missing, cls.sort_value, cls.created_at, cls.submission_id)


class LeaderboardEntry(_RankOrder, Base):
    """One submission's place on its track's board (rank order: `_RankOrder`), with the rank
    confidence of its ranking metric (`app.submissions.confidence`): the 95 % bootstrap interval
    [`ci_low`, `ci_high`] over its sessions, or in `ci_note` why it has none."""

    __tablename__ = "leaderboard_entries"
    __table_args__ = (
        Index(
            "ix_leaderboard_entries_order",
            "track_id",
            "incomplete",
            "missing",
            "sort_value",
            "created_at",
            "submission_id",
        ),
    )

    submission_id: Mapped[int] = mapped_column(
        ForeignKey("submissions.id", ondelete="CASCADE"), primary_key=True
    )
    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"))
    aggregate_id: Mapped[int] = mapped_column(ForeignKey("aggregate_results.id", ondelete="CASCADE"))
    gt_version_id: Mapped[int] = mapped_column(ForeignKey("ground_truth_versions.id", ondelete="CASCADE"))
    scorer_version: Mapped[str] = mapped_column(String(32))
    n_sessions: Mapped[int] = mapped_column(Integer)
    n_failed: Mapped[int] = mapped_column(Integer)
    # The track's columns (`app.leaderboard` column keys) flattened from the aggregate's metrics.
    columns: Mapped[dict[str, Any]] = mapped_column(JSON)
    ci_low: Mapped[float | None] = mapped_column(Float)
    ci_high: Mapped[float | None] = mapped_column(Float)
    ci_note: Mapped[str | None] = mapped_column(String(200))
    # Mapping tracks: the aggregate's robustness curve (ATE thresholds, fraction of sessions below).
    robustness_curve: Mapped[dict[str, Any] | None] = mapped_column(JSON)


class LeaderboardSessionEntry(_RankOrder, Base):
    """One submission's place on one session's board of its track, from the session result that
    belongs to the entry's ranked aggregate (same versions)."""

    __tablename__ = "leaderboard_session_entries"
    __table_args__ = (
        Index(
            "ix_leaderboard_session_entries_order",
            "track_id",
            "session_id",
            "incomplete",
            "missing",
            "sort_value",
            "created_at",
            "submission_id",
        ),
    )

    submission_id: Mapped[int] = mapped_column(
        ForeignKey("submissions.id", ondelete="CASCADE"), primary_key=True
    )
    session_id: Mapped[int] = mapped_column(
        ForeignKey("benchmark_sessions.id", ondelete="CASCADE"), primary_key=True
    )
    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"))
    error: Mapped[str | None] = mapped_column(Text)
    columns: Mapped[dict[str, Any]] = mapped_column(JSON)
