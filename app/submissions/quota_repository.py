"""Queries of the anti-overfitting quota; the rules they serve are in `app.submissions.quota`.

Which uploads count (`charged`): the normal quota charges a submission in a `QUOTA_STATUSES` status
if it was never re-scored, else unless its outcome before the first re-score was `failed`,
`rejected` or `cancelled`; the rejected quota charges a `rejected` one likewise. Times are upload
times (`Submission.created_at`, `RuleEvent.created_at`), UTC.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Literal

from sqlalchemy import ColumnElement, and_, func, or_, select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session, aliased

from app.models import QuotaCounter, RuleEvent, Submission, SubmissionStatus
from app.submissions.repository import QUOTA_STATUSES

Quota = Literal["normal", "rejected"]

RESCORE_EVENT = "rescore"
REFUSED_UPLOAD_EVENT = "upload_refused"
# Outcomes (rule event kinds) that take a submission out of the normal quota.
_UNCHARGED_OUTCOMES = (
    SubmissionStatus.FAILED.value,
    SubmissionStatus.REJECTED.value,
    SubmissionStatus.CANCELLED.value,
)


def _first_rescore_id() -> ColumnElement[int | None]:
    """Id of the submission's first `rescore` rule event (NULL: never re-scored); correlated."""
    rescore = aliased(RuleEvent)
    return (
        select(func.min(rescore.id))
        .where(
            rescore.user_id == Submission.user_id,
            rescore.track_id == Submission.track_id,
            rescore.submission_id == Submission.id,
            rescore.kind == RESCORE_EVENT,
        )
        .correlate(Submission)
        .scalar_subquery()
    )


def _outcome_before_first_rescore(kinds: Sequence[str]) -> ColumnElement[bool]:
    event = aliased(RuleEvent)
    return (
        select(event.id)
        .where(
            event.user_id == Submission.user_id,
            event.track_id == Submission.track_id,
            event.submission_id == Submission.id,
            event.kind.in_(list(kinds)),
            event.id < _first_rescore_id(),
        )
        .correlate(Submission)
        .exists()
    )


def charged(quota: Quota) -> ColumnElement[bool]:
    """Whether a submission row counts against the user's `normal` or `rejected` quota (module
    docstring): its status if it was never re-scored, else its outcome before the first re-score."""
    never_rescored = _first_rescore_id().is_(None)
    if quota == "normal":
        return or_(
            and_(never_rescored, Submission.status.in_([s.value for s in QUOTA_STATUSES])),
            and_(~never_rescored, ~_outcome_before_first_rescore(_UNCHARGED_OUTCOMES)),
        )
    if quota == "rejected":
        return or_(
            and_(never_rescored, Submission.status == SubmissionStatus.REJECTED.value),
            and_(~never_rescored, _outcome_before_first_rescore((SubmissionStatus.REJECTED.value,))),
        )
    raise ValueError(f"quota must be 'normal' or 'rejected', not {quota!r}")


class QuotaRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def lock_counter(self, user_id: int, track_id: int) -> QuotaCounter:
        """The (user, track) counter row, created if needed, locked FOR UPDATE until commit."""
        dialect = self.db.get_bind().dialect.name
        insert = postgresql.insert if dialect == "postgresql" else sqlite.insert
        self.db.execute(
            insert(QuotaCounter)
            .values(user_id=user_id, track_id=track_id, accepted_total=0)
            .on_conflict_do_nothing(index_elements=["user_id", "track_id"])
        )
        counter = self.db.scalars(
            select(QuotaCounter)
            .where(QuotaCounter.user_id == user_id, QuotaCounter.track_id == track_id)
            .with_for_update()
            .execution_options(populate_existing=True)
        ).one()
        return counter

    def charged_times(self, user_id: int, track_id: int, since: datetime, quota: Quota) -> list[datetime]:
        """Upload times (ascending) of the user's submissions to the track after `since` that count
        against `quota`."""
        return list(
            self.db.scalars(
                select(Submission.created_at)
                .where(
                    Submission.user_id == user_id,
                    Submission.track_id == track_id,
                    Submission.created_at > since,
                    charged(quota),
                )
                .order_by(Submission.created_at)
            ).all()
        )

    def last_charged(self, user_id: int, track_id: int) -> datetime | None:
        """Upload time of the user's newest submission to the track that counts against the normal
        quota (what the minimum gap is measured from)."""
        return self.db.scalar(
            select(func.max(Submission.created_at)).where(
                Submission.user_id == user_id, Submission.track_id == track_id, charged("normal")
            )
        )

    def refused_times(self, user_id: int, track_id: int, since: datetime) -> list[datetime]:
        """Times of the user's uploads to the track refused for their content after `since`
        (`upload_refused` rule events; they count against the rejected quota)."""
        return list(
            self.db.scalars(
                select(RuleEvent.created_at).where(
                    RuleEvent.user_id == user_id,
                    RuleEvent.track_id == track_id,
                    RuleEvent.kind == REFUSED_UPLOAD_EVENT,
                    RuleEvent.created_at > since,
                )
            ).all()
        )
