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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy.orm import Session

from app.accounts.service import require_admin
from app.benchmarks.repository import BenchmarkRepository
from app.benchmarks.service import get_track
from app.core import storage
from app.core.errors import BadRequest
from app.models import Method, SessionResult, Submission, SubmissionStatus, User, utcnow
from app.plots.figures import figure_alt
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
class FigureView:
    """One stored figure of a session result, as pages and the API list it."""

    id: int
    session: str
    name: str  # `app.plots.inputs.FigureName`
    alt: str
    width_px: int
    height_px: int
    url: str  # the API's (`Authorization` header)
    page_url: str  # the same image for a browser (session cookie): pages use this one
    gt_version: int | None
    scorer_version: str


@dataclass(frozen=True)
class FigureImage:
    """A figure's PNG and how it may be cached: `public` when anyone may see the submission."""

    content: bytes
    etag: str
    public: bool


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
    figures: tuple[FigureView, ...] = ()  # of the shown results, per session in track order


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
    figures: tuple[FigureView, ...] = ()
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
        figures = _figure_views(
            db,
            submission.id,
            rows,
            names,
            version_numbers.get(aggregate.gt_version_id),
            aggregate.scorer_version,
        )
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
        figures=figures,
    )


def figure_url(submission_id: int, figure_id: int, *, page: bool = False) -> str:
    """Where a figure is served: the API's path, or the page's (`page`, same rule and bytes)."""
    return f"{'' if page else '/api/v1'}/submissions/{submission_id}/figures/{figure_id}"


def _figure_views(
    db: Session,
    submission_id: int,
    rows: Sequence[SessionResult],
    names: Mapping[int, str],
    gt_version: int | None,
    scorer_version: str,
) -> tuple[FigureView, ...]:
    """The figures of these result rows (one statement), in row order then drawing order."""
    session_of = {r.id: names[r.session_id] for r in rows}
    return tuple(
        FigureView(
            id=f.id,
            session=session_of[f.session_result_id],
            name=f.name,
            alt=figure_alt(f.name, session_of[f.session_result_id]),
            width_px=f.width_px,
            height_px=f.height_px,
            url=figure_url(submission_id, f.id),
            page_url=figure_url(submission_id, f.id, page=True),
            gt_version=gt_version,
            scorer_version=scorer_version,
        )
        for f in SubmissionRepository(db).figures_of_results([r.id for r in rows])
    )


def submission_figures(
    db: Session, submission_id: int, viewer: User | None, *, now: datetime | None = None
) -> tuple[FigureView, ...]:
    """The figures of the results a submission is shown with (the submission page, the method
    page); the same 404 as `submission_view` when `viewer` may not see it."""
    return submission_view(db, submission_id, viewer, now=now).figures


def figure_image(
    db: Session, submission_id: int, figure_id: int, viewer: User | None, *, now: datetime | None = None
) -> FigureImage:
    """A figure's PNG, for whoever may see its submission (`service.get_visible`: else 404, as for
    a missing one); a figure id of another submission is a 404 too."""
    now = now or utcnow()
    submission = service.get_visible(db, submission_id, viewer, now=now)
    found = SubmissionRepository(db).figure_of_submission(submission.id, figure_id)
    if found is None:
        raise SubmissionNotFound(
            f"submission {submission_id} has no figure {figure_id}", code="figure_not_found"
        )
    figure, _ = found
    return FigureImage(
        content=storage.read_bytes(db, figure.file_id),
        etag=f'"{figure.sha256[:32]}"',
        public=service.is_public(submission, now),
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


# ---- moderation ----------------------------------------------------------------------------------

ADMIN_PAGE_SIZE = 50


@dataclass(frozen=True)
class ModerationRowView:
    id: int
    status: str
    error: str | None
    track: str
    method_id: int
    method_name: str
    owner: str
    published: bool
    anonymous: bool
    hidden: bool
    flagged: bool
    verified: bool
    is_baseline: bool
    created_at: datetime
    finished_at: datetime | None


@dataclass(frozen=True)
class ModerationPageView:
    rows: tuple[ModerationRowView, ...]
    total: int
    page: int
    pages: int
    statuses: tuple[str, ...]  # what the status filter offers


def moderation_page(
    db: Session,
    admin: User,
    *,
    status: str | None = None,
    track: str | None = None,
    flagged: bool | None = None,
    page: int = 1,
    per_page: int = ADMIN_PAGE_SIZE,
) -> ModerationPageView:
    """Admins: one page of every submission (private ones included), newest first, filtered by
    status, track and the flagged mark. An unknown status or track is a 4xx naming the known ones."""
    require_admin(admin)
    statuses = tuple(s.value for s in SubmissionStatus)
    if status is not None and status not in statuses:
        raise BadRequest(f"no status {status!r} (statuses: {', '.join(statuses)})", code="bad_filter")
    track_id = get_track(db, track).id if track else None
    rows, total = SubmissionRepository(db).moderation_page(
        status=status, track_id=track_id, flagged=flagged, limit=per_page, offset=(page - 1) * per_page
    )
    return ModerationPageView(
        rows=tuple(
            ModerationRowView(
                id=sub.id,
                status=str(sub.status),
                error=sub.error,
                track=track_name,
                method_id=sub.method_id,
                method_name=method_name,
                owner=owner,
                published=sub.published,
                anonymous=sub.anonymous,
                hidden=sub.hidden,
                flagged=sub.flagged,
                verified=sub.verified,
                is_baseline=sub.is_baseline,
                created_at=sub.created_at,
                finished_at=sub.finished_at,
            )
            for sub, track_name, method_name, owner in rows
        ),
        total=total,
        page=page,
        pages=max(1, -(-total // per_page)),
        statuses=statuses,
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
    bibtex: str  # the owner's entry, "" when none was given
    user_id: int
    owner: str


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
        bibtex=method.bibtex,
        user_id=method.user_id,
        owner=method.user.name,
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


#: The status page's median time from upload to score is over the submissions scored in this
#: window, and (a second figure that still says something on a quiet day) over the last this many.
MEDIAN_WINDOW = timedelta(hours=24)
MEDIAN_LAST = 100


@dataclass(frozen=True)
class QueueStatusView:
    submissions: dict[str, int]  # status -> count, every status present
    finished_last_hour: int
    finished_last_day: int
    # Median seconds from upload to score (first scorings only; None: none to take it over).
    median_upload_to_score_s_last_day: float | None
    scored_last_day: int  # how many the median above is over
    median_upload_to_score_s_last_100: float | None
    scored_last_100: int  # how many the median above is over (at most MEDIAN_LAST)


def queue_status(db: Session, *, now: datetime | None = None) -> QueueStatusView:
    """Counts per status, the number finished in the last hour and day, and the median time from
    upload to score over the last 24 h and over the last 100 scored submissions (the status page;
    `SubmissionRepository.upload_to_score_medians` says which submissions count)."""
    now = now or utcnow()
    repo = SubmissionRepository(db)
    median_day, n_day, median_last, n_last = repo.upload_to_score_medians(now - MEDIAN_WINDOW, MEDIAN_LAST)
    return QueueStatusView(
        submissions=repo.count_by_status(),
        finished_last_hour=repo.finished_since(now - timedelta(hours=1)),
        finished_last_day=repo.finished_since(now - timedelta(days=1)),
        median_upload_to_score_s_last_day=median_day,
        scored_last_day=n_day,
        median_upload_to_score_s_last_100=median_last,
        scored_last_100=n_last,
    )
