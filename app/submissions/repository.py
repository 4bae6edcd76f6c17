"""Queries on methods, submissions, results and rule events (the quota's are in quota_repository)."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.models import (
    AggregateResult,
    Method,
    RuleEvent,
    SessionResult,
    Submission,
    SubmissionStatus,
)

# Statuses that use up the normal quota: everything a user caused, except a system fault (`failed`),
# a bad upload (`rejected`, its own small quota) and a submission cancelled before scoring.
QUOTA_STATUSES = (
    SubmissionStatus.RECEIVED,
    SubmissionStatus.QUEUED,
    SubmissionStatus.RUNNING,
    SubmissionStatus.SCORED,
    SubmissionStatus.WITHDRAWN,
)


class MethodRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def by_name(self, user_id: int, name: str) -> Method | None:
        return self.db.scalars(select(Method).where(Method.user_id == user_id, Method.name == name)).first()

    def get(self, method_id: int) -> Method | None:
        return self.db.get(Method, method_id)

    def of_user(self, user_id: int) -> Sequence[Method]:
        return self.db.scalars(select(Method).where(Method.user_id == user_id).order_by(Method.id)).all()

    def add(self, method: Method) -> Method:
        self.db.add(method)
        self.db.flush()
        return method


class SubmissionRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def get(self, submission_id: int) -> Submission | None:
        return self.db.get(Submission, submission_id)

    def get_for_update(self, submission_id: int) -> Submission | None:
        """The row, locked until commit (PostgreSQL FOR UPDATE; SQLite holds the database write lock)."""
        return self.db.scalars(
            select(Submission)
            .where(Submission.id == submission_id)
            .with_for_update()
            .execution_options(populate_existing=True)
        ).first()

    def add(self, submission: Submission) -> Submission:
        self.db.add(submission)
        self.db.flush()
        return submission

    def of_user(self, user_id: int, *, track_id: int | None = None, limit: int = 200) -> Sequence[Submission]:
        query = select(Submission).where(Submission.user_id == user_id)
        if track_id is not None:
            query = query.where(Submission.track_id == track_id)
        return self.db.scalars(query.order_by(Submission.id.desc()).limit(limit)).all()

    def stale_queued(self, sent_before: datetime) -> Sequence[Submission]:
        return self.db.scalars(
            select(Submission)
            .where(
                Submission.status.in_([SubmissionStatus.QUEUED.value, SubmissionStatus.RECEIVED.value]),
                (Submission.last_sent_at.is_(None)) | (Submission.last_sent_at < sent_before),
            )
            .order_by(Submission.id)
            .with_for_update(skip_locked=True)
        ).all()

    def expired_leases(self, now: datetime) -> Sequence[Submission]:
        return self.db.scalars(
            select(Submission)
            .where(
                Submission.status == SubmissionStatus.RUNNING.value,
                (Submission.lease_expires_at.is_(None)) | (Submission.lease_expires_at < now),
            )
            .order_by(Submission.id)
            .with_for_update(skip_locked=True)
        ).all()

    def of_track_with_status(self, track_ids: Sequence[int], statuses: Sequence[str]) -> Sequence[Submission]:
        return self.db.scalars(
            select(Submission)
            .where(Submission.track_id.in_(track_ids), Submission.status.in_([str(s) for s in statuses]))
            .order_by(Submission.id)
        ).all()

    # ---- results ----
    def aggregate(
        self, submission_id: int, gt_version_id: int, scorer_version: str
    ) -> AggregateResult | None:
        return self.db.scalars(
            select(AggregateResult).where(
                AggregateResult.submission_id == submission_id,
                AggregateResult.gt_version_id == gt_version_id,
                AggregateResult.scorer_version == scorer_version,
            )
        ).first()

    def latest_aggregate(self, submission_id: int) -> AggregateResult | None:
        return self.db.scalars(
            select(AggregateResult)
            .where(AggregateResult.submission_id == submission_id)
            .order_by(AggregateResult.id.desc())
            .limit(1)
        ).first()

    def aggregates(self, submission_id: int) -> Sequence[AggregateResult]:
        return self.db.scalars(
            select(AggregateResult)
            .where(AggregateResult.submission_id == submission_id)
            .order_by(AggregateResult.id)
        ).all()

    def session_results(
        self, submission_id: int, gt_version_id: int, scorer_version: str
    ) -> Sequence[SessionResult]:
        return self.db.scalars(
            select(SessionResult)
            .where(
                SessionResult.submission_id == submission_id,
                SessionResult.gt_version_id == gt_version_id,
                SessionResult.scorer_version == scorer_version,
            )
            .order_by(SessionResult.id)
        ).all()

    def delete_results(self, submission_id: int, gt_version_id: int, scorer_version: str) -> None:
        """Remove a (partial) result set for these versions so that a re-run leaves exactly one."""
        for row in self.session_results(submission_id, gt_version_id, scorer_version):
            self.db.delete(row)
        aggregate = self.aggregate(submission_id, gt_version_id, scorer_version)
        if aggregate is not None:
            self.db.delete(aggregate)
        self.db.flush()

    def add_event(self, event: RuleEvent) -> None:
        self.db.add(event)

    def count_by_status(self) -> dict[str, int]:
        rows = self.db.execute(select(Submission.status, func.count()).group_by(Submission.status)).all()
        counts = {s.value: 0 for s in SubmissionStatus}
        counts.update({str(status): int(n) for status, n in rows})
        return counts

    def finished_since(self, since: datetime) -> int:
        return int(
            self.db.scalar(
                select(func.count()).select_from(Submission).where(Submission.finished_at >= since)
            )
            or 0
        )
