"""Methods, submissions, their results (versioned, with history) and the quota/rule ledger."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    CheckConstraint,
    Enum,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy import false as sa_false
from sqlalchemy.orm import Mapped, mapped_column, relationship

from app.models.accounts import User
from app.models.base import Base, UTCDateTime, utcnow
from app.models.benchmarks import Track


class SubmissionStatus(StrEnum):
    """Lifecycle (DESIGN §6): received → queued → running → scored, or rejected/failed/cancelled/withdrawn."""

    RECEIVED = "received"
    QUEUED = "queued"
    RUNNING = "running"
    SCORED = "scored"
    REJECTED = "rejected"
    FAILED = "failed"
    CANCELLED = "cancelled"
    WITHDRAWN = "withdrawn"


# The status groups, defined once (DESIGN §6); `app.submissions.lifecycle` owns the transitions.

#: Waiting or being scored: a worker may still act on it; withdrawing it cancels it.
ACTIVE_STATUSES = (SubmissionStatus.RECEIVED, SubmissionStatus.QUEUED, SubmissionStatus.RUNNING)

#: Finished: no worker acts on it until the host re-scores it.
TERMINAL_STATUSES = (
    SubmissionStatus.SCORED,
    SubmissionStatus.REJECTED,
    SubmissionStatus.FAILED,
    SubmissionStatus.CANCELLED,
    SubmissionStatus.WITHDRAWN,
)

#: What a re-score may re-queue: rejected ones were bad input, cancelled and withdrawn ones were
#: taken back by their owner, active ones are already on their way.
RESCORE_STATUSES = (SubmissionStatus.SCORED, SubmissionStatus.FAILED)

#: Statuses whose latest results stay on the leaderboard: scored, and a previously scored entry that
#: is being re-scored (queued/running again) or whose re-score failed for a system fault (`failed`:
#: never the user's loss). Only a successful scoring writes results, so an entry in one of these
#: states with results was scored once. `rejected`, `cancelled` and `withdrawn` never rank.
RANKED_STATUSES = (
    SubmissionStatus.SCORED,
    SubmissionStatus.RECEIVED,
    SubmissionStatus.QUEUED,
    SubmissionStatus.RUNNING,
    SubmissionStatus.FAILED,
)

#: Statuses that use up the normal quota: everything a user caused, except a system fault
#: (`failed`), a bad upload (`rejected`, its own small quota) and a submission cancelled before scoring.
QUOTA_STATUSES = (
    SubmissionStatus.RECEIVED,
    SubmissionStatus.QUEUED,
    SubmissionStatus.RUNNING,
    SubmissionStatus.SCORED,
    SubmissionStatus.WITHDRAWN,
)

_STATUS_SQL = ", ".join(f"'{s.value}'" for s in SubmissionStatus)


class RuleEventKind(StrEnum):
    """What a rule-event row records (the `kind` column). Lifecycle transitions write the first
    group (`app.submissions.lifecycle`); the quota, moderation and login throttle write the rest."""

    ACCEPTED = "accepted"
    CLAIMED = "claimed"
    LEASE_TAKEN_OVER = "lease_taken_over"
    LEASE_RELEASED = "lease_released"
    REQUEUED = "requeued"
    SCORED = "scored"
    REJECTED = "rejected"
    FAILED = "failed"
    CANCELLED = "cancelled"
    WITHDRAWN = "withdrawn"
    RESCORE = "rescore"
    UPLOAD_REFUSED = "upload_refused"
    QUOTA_REFUSED = "quota_refused"
    MODERATION = "moderation"
    LOGIN_FAILED = "login_failed"


# The stored strings are the enum's values (not its member names), in a VARCHAR guarded by the
# named CHECK constraint below, so the column's schema is the one the migrations already create.
_STATUS_TYPE = Enum(
    SubmissionStatus,
    native_enum=False,
    create_constraint=False,
    length=16,
    values_callable=lambda statuses: [s.value for s in statuses],
    validate_strings=True,
)


class Method(Base):
    """A user's method, with KITTI-style metadata (setting = sensors used, runtime, hardware)."""

    __tablename__ = "methods"
    __table_args__ = (UniqueConstraint("user_id", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(100))
    setting: Mapped[str] = mapped_column(String(100), default="")
    # Declared scale-free (monocular camera only): mapping tracks align it with Sim(3) instead of SE(3).
    monocular: Mapped[bool] = mapped_column(Boolean, default=False, server_default=sa_false())
    description: Mapped[str] = mapped_column(Text, default="")
    runtime_s: Mapped[float | None] = mapped_column(Float)
    hardware: Mapped[str] = mapped_column(String(200), default="")
    paper_url: Mapped[str] = mapped_column(String(500), default="")
    code_url: Mapped[str] = mapped_column(String(500), default="")
    # The owner's citation, one checked BibTeX entry (`app.submissions.bibtex`); empty: generated.
    bibtex: Mapped[str] = mapped_column(Text, default="", server_default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, onupdate=utcnow)

    user: Mapped[User] = relationship()


class Submission(Base):
    """One upload for one track. The archive is a stored file; results are rows keyed by versions."""

    __tablename__ = "submissions"
    __table_args__ = (
        CheckConstraint(f"status IN ({_STATUS_SQL})", name="status"),
        Index("ix_submissions_status_queued_at", "status", "queued_at"),
        Index("ix_submissions_user_id_track_id_created_at", "user_id", "track_id", "created_at"),
        # The status figures: finished in the last hour/day, the last 100 scored (median wait).
        Index("ix_submissions_finished_at", "finished_at"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"))
    method_id: Mapped[int] = mapped_column(ForeignKey("methods.id", ondelete="CASCADE"), index=True)
    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"), index=True)
    # Written only by `app.submissions.lifecycle` (tests/submissions/test_lifecycle.py checks it).
    status: Mapped[SubmissionStatus] = mapped_column(_STATUS_TYPE, default=SubmissionStatus.RECEIVED)
    format: Mapped[str] = mapped_column(String(16))
    description: Mapped[str] = mapped_column(Text, default="")
    archive_file_id: Mapped[int] = mapped_column(ForeignKey("stored_files.id"))
    archive_filename: Mapped[str] = mapped_column(String(255))
    # The archive's members mapped to sessions at upload: {"<member>": "<session name>"}.
    manifest: Mapped[dict[str, Any]] = mapped_column(JSON)

    anonymous: Mapped[bool] = mapped_column(Boolean, default=False)
    published: Mapped[bool] = mapped_column(Boolean, default=False)
    hidden: Mapped[bool] = mapped_column(Boolean, default=False)
    flagged: Mapped[bool] = mapped_column(Boolean, default=False)
    verified: Mapped[bool] = mapped_column(Boolean, default=False)
    is_baseline: Mapped[bool] = mapped_column(Boolean, default=False)

    error: Mapped[str | None] = mapped_column(Text)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    worker_id: Mapped[str | None] = mapped_column(String(200))
    lease_expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime)

    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    queued_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    last_sent_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    published_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    withdrawn_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime)

    user: Mapped[User] = relationship()
    method: Mapped[Method] = relationship()
    track: Mapped[Track] = relationship()


class SessionResult(Base):
    """Scores of one session of one submission against one ground-truth version with one scorer version."""

    __tablename__ = "session_results"
    __table_args__ = (UniqueConstraint("submission_id", "session_id", "gt_version_id", "scorer_version"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    submission_id: Mapped[int] = mapped_column(ForeignKey("submissions.id", ondelete="CASCADE"), index=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("benchmark_sessions.id", ondelete="CASCADE"))
    gt_version_id: Mapped[int] = mapped_column(ForeignKey("ground_truth_versions.id", ondelete="CASCADE"))
    scorer_version: Mapped[str] = mapped_column(String(32))
    ok: Mapped[bool] = mapped_column(Boolean)
    error: Mapped[str | None] = mapped_column(Text)
    metrics: Mapped[dict[str, Any]] = mapped_column(JSON)
    series_file_id: Mapped[int | None] = mapped_column(ForeignKey("stored_files.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class ResultFigure(Base):
    """One PNG figure of one session result (`app.plots.inputs.FigureName`), drawn by the worker
    after scoring. It belongs to the result row, so it carries that row's ground-truth and scorer
    versions: a re-score for other versions draws new figures and leaves these with the old rows."""

    __tablename__ = "result_figures"
    __table_args__ = (UniqueConstraint("session_result_id", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    session_result_id: Mapped[int] = mapped_column(
        ForeignKey("session_results.id", ondelete="CASCADE"), index=True
    )
    name: Mapped[str] = mapped_column(String(32))
    file_id: Mapped[int] = mapped_column(ForeignKey("stored_files.id"))
    width_px: Mapped[int] = mapped_column(Integer)
    height_px: Mapped[int] = mapped_column(Integer)
    size_bytes: Mapped[int] = mapped_column(Integer)
    sha256: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class AggregateResult(Base):
    """Pooled scores of one submission for one (ground-truth version, scorer version); history is kept.

    `rank_value` is the track's ranking metric (odometry: pooled drift t_err %, lower better; mapping:
    mean ATE RMSE m, lower better; place recognition: pooled N_tp/L per m, higher better).
    """

    __tablename__ = "aggregate_results"
    __table_args__ = (UniqueConstraint("submission_id", "gt_version_id", "scorer_version"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    submission_id: Mapped[int] = mapped_column(ForeignKey("submissions.id", ondelete="CASCADE"), index=True)
    gt_version_id: Mapped[int] = mapped_column(
        ForeignKey("ground_truth_versions.id", ondelete="CASCADE"), index=True
    )
    scorer_version: Mapped[str] = mapped_column(String(32))
    complete: Mapped[bool] = mapped_column(Boolean)
    n_sessions: Mapped[int] = mapped_column(Integer)
    n_failed: Mapped[int] = mapped_column(Integer)
    rank_value: Mapped[float | None] = mapped_column(Float)
    metrics: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class QuotaCounter(Base):
    """The row a quota check locks (SELECT ... FOR UPDATE) so concurrent uploads of one user serialise."""

    __tablename__ = "quota_counters"

    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), primary_key=True)
    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"), primary_key=True)
    accepted_total: Mapped[int] = mapped_column(Integer, default=0)
    last_accepted_at: Mapped[datetime | None] = mapped_column(UTCDateTime)


class RuleEvent(Base):
    """Ledger of rule-relevant events: accepted, rejected, failed, withdrawn, quota refusals, rescoring."""

    __tablename__ = "rule_events"
    __table_args__ = (
        Index("ix_rule_events_user_id_track_id_created_at", "user_id", "track_id", "created_at"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"))
    track_id: Mapped[int | None] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"))
    submission_id: Mapped[int | None] = mapped_column(ForeignKey("submissions.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(32))
    detail: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
