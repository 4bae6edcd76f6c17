"""The ranking query: published, visible entries of a track with their latest results."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import ColumnElement, Row, and_, or_, select
from sqlalchemy.orm import Session

from app.models import (
    RANKED_STATUSES,
    AggregateResult,
    GroundTruthVersion,
    Method,
    SessionResult,
    Submission,
    User,
)
from app.submissions.repository import shown_aggregates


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
    ) -> Sequence[Row[Submission, AggregateResult, GroundTruthVersion, Method, User]]:
        """Rows (submission, aggregate, its ground-truth version, method, owner) of not hidden,
        unexpired submissions in `RANKED_STATUSES` that have results; published ones, plus every one
        of `include_private_of`.

        The aggregate of each submission is the one for (`gt_version_id`, `scorer_version`) when it
        exists, otherwise its most recent one (highest id: a scoring run replaces its rows), so an
        entry keeps its last numbers while it is re-scored and switches when the new ones land."""
        current = and_(
            AggregateResult.gt_version_id == gt_version_id, AggregateResult.scorer_version == scorer_version
        )
        chosen = shown_aggregates(current, Submission.track_id == track_id)
        visible: ColumnElement[bool] = Submission.published.is_(True)
        if include_private_of is not None:
            visible = or_(visible, Submission.user_id == include_private_of)
        query = (
            select(Submission, AggregateResult, GroundTruthVersion, Method, User)
            .join(chosen, chosen.c.submission_id == Submission.id)
            .join(AggregateResult, AggregateResult.id == chosen.c.aggregate_id)
            .join(GroundTruthVersion, GroundTruthVersion.id == AggregateResult.gt_version_id)
            .join(Method, Method.id == Submission.method_id)
            .join(User, User.id == Submission.user_id)
            .where(
                Submission.track_id == track_id,
                Submission.status.in_([s.value for s in RANKED_STATUSES]),
                Submission.hidden.is_(False),
                visible,
                or_(Submission.expires_at.is_(None), Submission.expires_at > now),
            )
        )
        if setting:
            query = query.where(Method.setting == setting)
        return self.db.execute(query).all()

    def session_results(
        self, versions: dict[int, tuple[int, str]], session_id: int
    ) -> dict[int, SessionResult]:
        """One session's result per submission, for the (ground-truth version id, scorer version) of
        that submission's ranked aggregate (`versions`: submission id -> versions)."""
        if not versions:
            return {}
        rows = self.db.scalars(
            select(SessionResult).where(
                SessionResult.submission_id.in_(list(versions)), SessionResult.session_id == session_id
            )
        ).all()
        return {
            r.submission_id: r
            for r in rows
            if versions[r.submission_id] == (r.gt_version_id, r.scorer_version)
        }
