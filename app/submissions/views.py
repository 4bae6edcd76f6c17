"""What the API and the pages show of submissions and methods: typed, frozen views.

Each public function here is the one service call behind an endpoint (and, later, a page): it
checks who may see or change what, reads through the repositories and returns a view; nothing of
the ORM leaves. The changes they wrap (publish, withdraw, moderation) are `app.submissions.service`'s;
like every service, these flush and never commit.

Visibility (as in `service`): the owner and admins see all of a submission; others see it only when
it is public (published, not hidden, not expired) and never learn the owner of an anonymous entry.
A method is visible to others once one of its submissions is public and not anonymous.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy.orm import Session

from app.benchmarks.repository import BenchmarkRepository
from app.benchmarks.service import get_track
from app.models import Method, Submission, User, utcnow
from app.scoring import SCORER_VERSION
from app.submissions import service
from app.submissions.exceptions import SubmissionNotFound
from app.submissions.redaction import redact_hidden_transform
from app.submissions.repository import MethodRepository, SubmissionRepository

# ---- submissions ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ResultsView:
    """The results an entry is shown with (`service.results_of`: current versions, else latest)."""

    gt_version: int
    scorer_version: str
    complete: bool
    aggregate: dict[str, Any]  # the flat aggregate (`app.benchmarks.metrics`)
    sessions: dict[str, dict[str, Any]]  # session name -> {"ok", "error", **metrics}


@dataclass(frozen=True)
class ResultVersionView:
    """An earlier result set of the same submission (another ground-truth or scorer version)."""

    gt_version: int | None
    scorer_version: str
    complete: bool
    rank_value: float | None
    created_at: datetime


@dataclass(frozen=True)
class SubmissionView:
    id: int
    status: str
    error: str | None
    track: str
    method_id: int
    method_name: str
    format: str
    owner: str | None  # None for an anonymous entry shown to someone who may not manage it
    anonymous: bool
    published: bool
    hidden: bool
    verified: bool
    is_baseline: bool
    attempts: int
    created_at: datetime
    queued_at: datetime | None
    started_at: datetime | None
    finished_at: datetime | None
    results: ResultsView | None
    history: tuple[ResultVersionView, ...]
    can_manage: bool  # the viewer may publish, unpublish and withdraw it


def _session_result(row: Any, mapping_session: str | None) -> dict[str, Any]:
    """One session's stored result as the views show it: ok, error, its metrics and, for a
    place-recognition session, the mapping session it was localized against."""
    pair = {"mapping_session": mapping_session} if mapping_session else {}
    return {"ok": row.ok, "error": row.error, **pair, **row.metrics}


def _submission_view(db: Session, submission: Submission, viewer: User | None) -> SubmissionView:
    """The view of a submission the viewer may see (visibility was checked by the caller)."""
    aggregate, rows = service.results_of(db, submission)
    results = None
    history: list[ResultVersionView] = []
    if aggregate is not None:
        names = {s.id: s.name for s in submission.track.benchmark.sessions}
        hidden = {s.name for s in submission.track.benchmark.sessions if not s.groundtruth_public}
        # Place recognition: every session is named with its mapping session, scored or not.
        pairs = dict(BenchmarkRepository(db).track_session_names(submission.track_id))
        version_numbers = {
            v.id: v.number for v in BenchmarkRepository(db).gt_versions(submission.track.benchmark_id)
        }
        results = ResultsView(
            gt_version=version_numbers.get(aggregate.gt_version_id, 0),
            scorer_version=aggregate.scorer_version,
            complete=aggregate.complete,
            aggregate=dict(aggregate.metrics),
            # No fitted transform into a hidden session's ground-truth frame leaves the service.
            sessions=redact_hidden_transform(
                {names[r.session_id]: _session_result(r, pairs.get(names[r.session_id])) for r in rows},
                hidden,
            ),
        )
        history = [
            ResultVersionView(
                gt_version=version_numbers.get(older.gt_version_id),
                scorer_version=older.scorer_version,
                complete=older.complete,
                rank_value=older.rank_value,
                created_at=older.created_at,
            )
            for older in SubmissionRepository(db).aggregates(submission.id)
            if older.id != aggregate.id
        ]
    manages = service.can_manage(viewer, submission)
    return SubmissionView(
        id=submission.id,
        status=submission.status,
        error=submission.error,
        track=submission.track.name,
        method_id=submission.method_id,
        method_name=submission.method.name,
        format=submission.format,
        owner=submission.user.name if not submission.anonymous or manages else None,
        anonymous=submission.anonymous,
        published=submission.published,
        hidden=submission.hidden,
        verified=submission.verified,
        is_baseline=submission.is_baseline,
        attempts=submission.attempts,
        created_at=submission.created_at,
        queued_at=submission.queued_at,
        started_at=submission.started_at,
        finished_at=submission.finished_at,
        results=results,
        history=tuple(history),
        can_manage=manages,
    )


def submission_view(
    db: Session, submission_id: int, viewer: User | None, *, now: datetime | None = None
) -> SubmissionView:
    """Status and results of a submission; the same 404 as for a missing one when `viewer` may
    not see it."""
    return _submission_view(db, service.get_visible(db, submission_id, viewer, now=now), viewer)


def publish_submission(
    db: Session, submission_id: int, user: User, *, now: datetime | None = None
) -> SubmissionView:
    return _submission_view(db, service.publish(db, submission_id, user, now=now), user)


def unpublish_submission(db: Session, submission_id: int, user: User) -> SubmissionView:
    return _submission_view(db, service.unpublish(db, submission_id, user), user)


def withdraw_submission(
    db: Session, submission_id: int, user: User, *, now: datetime | None = None
) -> SubmissionView:
    return _submission_view(db, service.withdraw(db, submission_id, user, now=now), user)


def moderate_submission(
    db: Session, submission_id: int, admin: User, flags: Mapping[str, bool], *, now: datetime | None = None
) -> SubmissionView:
    """Admins: set hidden / flagged / verified / is_baseline (`service.moderate`)."""
    return _submission_view(db, service.moderate(db, submission_id, admin, dict(flags), now=now), admin)


@dataclass(frozen=True)
class SubmissionSummaryView:
    """One row of "my submissions"."""

    id: int
    status: str
    error: str | None
    track: str
    method_id: int
    method_name: str
    published: bool
    anonymous: bool
    created_at: datetime
    finished_at: datetime | None
    rank_value: float | None
    complete: bool | None  # None: no results yet


def my_submissions(db: Session, user: User, *, track: str | None = None) -> tuple[SubmissionSummaryView, ...]:
    """The user's newest 200 submissions (of `track`, or all), newest first, each with the rank
    value of the results it is shown with; a fixed number of statements whatever the count."""
    track_id = get_track(db, track).id if track else None
    rows = SubmissionRepository(db).summaries_of_user(user.id, SCORER_VERSION, track_id=track_id)
    return tuple(
        SubmissionSummaryView(
            id=submission.id,
            status=submission.status,
            error=submission.error,
            track=track_name,
            method_id=submission.method_id,
            method_name=method_name,
            published=submission.published,
            anonymous=submission.anonymous,
            created_at=submission.created_at,
            finished_at=submission.finished_at,
            rank_value=rank_value,
            complete=complete,
        )
        for submission, track_name, method_name, rank_value, complete in rows
    )


# ---- methods -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MethodView:
    id: int
    name: str
    setting: str
    monocular: bool
    description: str
    runtime_s: float | None
    hardware: str
    paper_url: str
    code_url: str


def _method_view(method: Method) -> MethodView:
    return MethodView(
        id=method.id,
        name=method.name,
        setting=method.setting,
        monocular=method.monocular,
        description=method.description,
        runtime_s=method.runtime_s,
        hardware=method.hardware,
        paper_url=method.paper_url,
        code_url=method.code_url,
    )


def my_methods(db: Session, user: User) -> tuple[MethodView, ...]:
    return tuple(_method_view(m) for m in MethodRepository(db).of_user(user.id))


def method_view(
    db: Session, method_id: int, viewer: User | None, *, now: datetime | None = None
) -> MethodView:
    """A method, for its owner and admins; for others only once one of its submissions is public
    and not anonymous (otherwise the same 404 as for a missing method)."""
    method = MethodRepository(db).get(method_id)
    if method is None:
        raise SubmissionNotFound(f"no method {method_id}", code="method_not_found")
    owner = viewer is not None and (viewer.is_admin or viewer.id == method.user_id)
    if not owner and not MethodRepository(db).has_public_entry(method.id, now or utcnow()):
        raise SubmissionNotFound(f"no method {method_id}", code="method_not_found")
    return _method_view(method)


def update_method(db: Session, method_id: int, user: User, changes: Mapping[str, Any]) -> MethodView:
    """The owner's edit of a method's metadata: each given, non-null field of `changes` is set."""
    method = MethodRepository(db).get(method_id)
    if method is None or method.user_id != user.id:
        raise SubmissionNotFound(f"you have no method {method_id}", code="method_not_found")
    for key, value in changes.items():
        if value is not None:
            setattr(method, key, value)
    return _method_view(method)


# ---- the queue -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class QueueStatusView:
    submissions: dict[str, int]  # status -> count, every status present
    finished_last_hour: int
    finished_last_day: int


def queue_status(db: Session, *, now: datetime | None = None) -> QueueStatusView:
    """Counts per status and the number finished in the last hour and day (the status page)."""
    now = now or utcnow()
    repo = SubmissionRepository(db)
    return QueueStatusView(
        submissions=repo.count_by_status(),
        finished_last_hour=repo.finished_since(now - timedelta(hours=1)),
        finished_last_day=repo.finished_since(now - timedelta(days=1)),
    )
