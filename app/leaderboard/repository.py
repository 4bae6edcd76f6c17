"""The ranking query: published, visible, scored entries of a track with current results."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import ColumnElement, Row, or_, select
from sqlalchemy.orm import Session

from app.models import AggregateResult, Method, SessionResult, Submission, SubmissionStatus, User


class LeaderboardRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def entries(
        self,
        track_id: int,
        gt_version_id: int,
        scorer_version: str,
        now: datetime,
        *,
        setting: str | None = None,
        include_private_of: int | None = None,
    ) -> Sequence[Row[Submission, AggregateResult, Method, User]]:
        """Rows (submission, aggregate, method, owner) of scored, not hidden, unexpired submissions with
        results for exactly these versions; published ones, plus every one of `include_private_of`."""
        visible: ColumnElement[bool] = Submission.published.is_(True)
        if include_private_of is not None:
            visible = or_(visible, Submission.user_id == include_private_of)
        query = (
            select(Submission, AggregateResult, Method, User)
            .join(AggregateResult, AggregateResult.submission_id == Submission.id)
            .join(Method, Method.id == Submission.method_id)
            .join(User, User.id == Submission.user_id)
            .where(
                Submission.track_id == track_id,
                Submission.status == SubmissionStatus.SCORED.value,
                Submission.hidden.is_(False),
                visible,
                or_(Submission.expires_at.is_(None), Submission.expires_at > now),
                AggregateResult.gt_version_id == gt_version_id,
                AggregateResult.scorer_version == scorer_version,
            )
        )
        if setting:
            query = query.where(Method.setting == setting)
        return self.db.execute(query).all()

    def session_results(
        self, submission_ids: Sequence[int], session_id: int, gt_version_id: int, scorer_version: str
    ) -> dict[int, SessionResult]:
        rows = self.db.scalars(
            select(SessionResult).where(
                SessionResult.submission_id.in_(list(submission_ids)),
                SessionResult.session_id == session_id,
                SessionResult.gt_version_id == gt_version_id,
                SessionResult.scorer_version == scorer_version,
            )
        ).all()
        return {r.submission_id: r for r in rows}
