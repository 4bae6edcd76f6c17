"""Anti-overfitting rules per track (DESIGN §6), checked under a lock so concurrent uploads serialise.

Per user and track: at most `max_per_day` submissions in any rolling 24 h and `max_per_month` in
any rolling 30 days, at least `min_gap_s` between two, and at most `max_rejected_per_day` rejected
uploads in 24 h (a separate, small quota). Admins (hosts submitting baselines) are exempt.

What counts is the user's own uploads, by their upload time (`created_at`), with the outcome the
user caused, never what the host did later:
- the normal quota charges every upload except a system fault (`failed`), a bad upload (`rejected`,
  its own quota) and one cancelled before it was scored;
- the rejected quota charges uploads the worker rejected plus uploads refused at upload time for
  their content (invalid archive, too large: an `upload_refused` rule event, see
  `record_refused_upload`), so nobody can send unlimited bad 50 MB uploads.
A re-score (`service.request_rescore`) is the host's action and moves submissions back to `queued`;
it writes a `rescore` rule event. For a submission with such an event, the outcome before its first
re-score decides (a `failed`/`rejected`/`cancelled` rule event older than it), not its current
status, so a re-score never uses up a user's quota or min-gap, and a re-score that fails or
rejects does not give quota back either.

Atomicity: `check_and_reserve` first locks the user's (user, track) counter row (`SELECT ... FOR
UPDATE` on PostgreSQL; on SQLite the request already holds the database write lock from `BEGIN
IMMEDIATE`), then counts, then the caller inserts the submission in the same transaction. A second
concurrent upload of the same user waits on the lock and then sees the first one's row. (An
`upload_refused` event is written after its request rolled back, i.e. after the lock was released:
an upload that was already waiting on the lock at that instant may still get through.)
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta

from app.core.errors import HTTPError
from app.models import RuleEvent, Track, User
from app.submissions.exceptions import QuotaExceeded
from app.submissions.quota_repository import REFUSED_UPLOAD_EVENT, RESCORE_EVENT, QuotaRepository
from app.submissions.repository import SubmissionRepository

__all__ = [
    "REFUSED_UPLOAD_EVENT",
    "RESCORE_EVENT",
    "QuotaStatus",
    "check_and_reserve",
    "quota_status",
    "record_refused_upload",
]

DAY = timedelta(days=1)
MONTH = timedelta(days=30)


@dataclass(frozen=True)
class QuotaStatus:
    """What is left for one user on one track at `now` (None = unlimited)."""

    remaining_day: int | None
    remaining_month: int | None
    remaining_rejected_day: int | None
    next_allowed_at: datetime | None  # when the next submission is allowed, if not now
    day_resets_at: datetime | None  # when the oldest submission of the 24 h window leaves it
    month_resets_at: datetime | None

    @property
    def allowed_now(self) -> bool:
        return self.next_allowed_at is None

    def headers(self) -> dict[str, str]:
        out = {}
        if self.remaining_day is not None:
            out["X-Quota-Remaining-Day"] = str(self.remaining_day)
        if self.remaining_month is not None:
            out["X-Quota-Remaining-Month"] = str(self.remaining_month)
        return out


def record_refused_upload(error: HTTPError, user: User, track: Track, now: datetime) -> RuleEvent:
    """Charge an upload refused for its content (`error`: the 413/422 about to be raised) to the
    track's rejected quota: an `upload_refused` rule event added to `error.audit`, which the request
    dependency (`app.core.deps.get_db`) stores in a transaction of its own after the request's
    rollback. Returns the event."""
    event = RuleEvent(
        user_id=user.id,
        track_id=track.id,
        kind=REFUSED_UPLOAD_EVENT,
        detail=f"{error.code}: {error.detail}"[:2000],
        created_at=now,
    )
    error.audit.append(event)
    return event


def quota_status(db_repo: SubmissionRepository, user: User, track: Track, now: datetime) -> QuotaStatus:
    if user.is_admin:
        return QuotaStatus(None, None, None, None, None, None)
    quotas = QuotaRepository(db_repo.db)
    month = quotas.charged_times(user.id, track.id, now - MONTH, "normal")
    day = [t for t in month if t > now - DAY]
    rejected = sorted(
        quotas.charged_times(user.id, track.id, now - DAY, "rejected")
        + quotas.refused_times(user.id, track.id, now - DAY)
    )
    waits: list[datetime] = []
    remaining_day = remaining_month = remaining_rejected = None
    if track.max_per_day is not None:
        remaining_day = max(0, track.max_per_day - len(day))
        if remaining_day == 0:
            waits.append(day[len(day) - track.max_per_day] + DAY)
    if track.max_per_month is not None:
        remaining_month = max(0, track.max_per_month - len(month))
        if remaining_month == 0:
            waits.append(month[len(month) - track.max_per_month] + MONTH)
    if track.max_rejected_per_day is not None:
        remaining_rejected = max(0, track.max_rejected_per_day - len(rejected))
        if remaining_rejected == 0:
            waits.append(rejected[len(rejected) - track.max_rejected_per_day] + DAY if rejected else now)
    if track.min_gap_s:
        last = quotas.last_charged(user.id, track.id)
        if last is not None and now - last < timedelta(seconds=track.min_gap_s):
            waits.append(last + timedelta(seconds=track.min_gap_s))
    return QuotaStatus(
        remaining_day=remaining_day,
        remaining_month=remaining_month,
        remaining_rejected_day=remaining_rejected,
        next_allowed_at=max(waits) if waits else None,
        day_resets_at=day[0] + DAY if day else None,
        month_resets_at=month[0] + MONTH if month else None,
    )


def check_and_reserve(repo: SubmissionRepository, user: User, track: Track, now: datetime) -> QuotaStatus:
    """Lock the user's counter for `track`, then raise `QuotaExceeded` (429 + Retry-After) or return
    the status *after* the submission about to be inserted."""
    counter = QuotaRepository(repo.db).lock_counter(user.id, track.id)
    status = quota_status(repo, user, track, now)
    if not status.allowed_now:
        assert status.next_allowed_at is not None
        wait_s = (status.next_allowed_at - now).total_seconds()
        reasons = []
        if status.remaining_day == 0:
            reasons.append(f"{track.max_per_day} submissions per 24 h")
        if status.remaining_month == 0:
            reasons.append(f"{track.max_per_month} per 30 days")
        if status.remaining_rejected_day == 0:
            reasons.append(f"{track.max_rejected_per_day} rejected uploads per 24 h")
        if not reasons:
            reasons.append(f"one submission every {track.min_gap_s:g} s")
        error = QuotaExceeded(
            f"track {track.name!r} allows {' and '.join(reasons)}; next submission allowed at "
            f"{status.next_allowed_at:%Y-%m-%d %H:%M:%S} UTC",
            retry_after_s=wait_s,
            headers=status.headers(),
        )
        error.audit.append(
            RuleEvent(
                user_id=user.id, track_id=track.id, kind="quota_refused", detail=error.detail, created_at=now
            )
        )
        raise error
    counter.accepted_total += 1
    counter.last_accepted_at = now
    return QuotaStatus(
        remaining_day=None if status.remaining_day is None else status.remaining_day - 1,
        remaining_month=None if status.remaining_month is None else status.remaining_month - 1,
        remaining_rejected_day=status.remaining_rejected_day,
        next_allowed_at=None,
        day_resets_at=status.day_resets_at or now + DAY,
        month_resets_at=status.month_resets_at or now + MONTH,
    )
