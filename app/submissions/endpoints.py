"""/api/v1/submissions, /api/v1/methods and /api/v1/tracks/{track}/quota."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Form, Query, Response, UploadFile, status
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.orm import Session

from app.accounts.dependencies import AdminUser, CurrentUser, OptionalUser
from app.core.deps import EntityId, SessionDep, SettingsDep, TasksDep
from app.core.errors import Forbidden
from app.core.text import Name
from app.models import Submission, User, utcnow
from app.submissions import service
from app.submissions.exceptions import SubmissionNotFound
from app.submissions.quota import QuotaStatus
from app.submissions.redaction import redact_hidden_transform
from app.submissions.repository import MethodRepository, SubmissionRepository
from app.submissions.schemas import (
    MethodUpdate,
    QuotaRead,
    ResultsRead,
    SubmissionAccepted,
    SubmissionCreate,
    SubmissionRead,
    SubmissionSummary,
)

router = APIRouter(tags=["submissions"])


def _quota_read(quota: QuotaStatus) -> QuotaRead:
    return QuotaRead(
        remaining_day=quota.remaining_day,
        remaining_month=quota.remaining_month,
        remaining_rejected_day=quota.remaining_rejected_day,
        next_allowed_at=quota.next_allowed_at,
        day_resets_at=quota.day_resets_at,
        month_resets_at=quota.month_resets_at,
    )


def submission_read(db: Session, submission: Submission, viewer: User | None) -> SubmissionRead:
    """The API view of a submission the viewer may see (results included: visibility was checked)."""
    aggregate, rows = service.results_of(db, submission)
    results = None
    if aggregate is not None:
        names = {s.id: s.name for s in submission.track.benchmark.sessions}
        hidden = {s.name for s in submission.track.benchmark.sessions if not s.groundtruth_public}
        version_numbers = {v.id: v.number for v in _versions(db, submission)}
        results = ResultsRead(
            gt_version=version_numbers.get(aggregate.gt_version_id, 0),
            scorer_version=aggregate.scorer_version,
            complete=aggregate.complete,
            aggregate=dict(aggregate.metrics),
            sessions=redact_hidden_transform(
                {names[r.session_id]: {"ok": r.ok, "error": r.error, **r.metrics} for r in rows}, hidden
            ),
        )
    history: list[dict[str, Any]] = []
    if aggregate is not None:
        version_numbers = {v.id: v.number for v in _versions(db, submission)}
        for older in SubmissionRepository(db).aggregates(submission.id):
            if older.id == aggregate.id:
                continue
            history.append(
                {
                    "gt_version": version_numbers.get(older.gt_version_id),
                    "scorer_version": older.scorer_version,
                    "complete": older.complete,
                    "rank_value": older.rank_value,
                    "created_at": older.created_at.isoformat(),
                }
            )
    show_owner = not submission.anonymous or service.can_manage(viewer, submission)
    return SubmissionRead(
        id=submission.id,
        status=submission.status,
        error=submission.error,
        track=submission.track.name,
        method_name=submission.method.name,
        format=submission.format,
        owner=submission.user.name if show_owner else None,
        anonymous=submission.anonymous,
        published=submission.published,
        is_baseline=submission.is_baseline,
        attempts=submission.attempts,
        created_at=submission.created_at,
        queued_at=submission.queued_at,
        started_at=submission.started_at,
        finished_at=submission.finished_at,
        results=results,
        history=history,
    )


def _versions(db: Session, submission: Submission) -> Any:
    from app.benchmarks.repository import BenchmarkRepository

    return BenchmarkRepository(db).gt_versions(submission.track.benchmark_id)


@router.post(
    "/submissions",
    status_code=status.HTTP_202_ACCEPTED,
    response_model=SubmissionAccepted,
    responses={413: {"description": "upload too large"}, 422: {}, 429: {"description": "quota exceeded"}},
)
def create_submission(
    response: Response,
    db: SessionDep,
    tasks: TasksDep,
    settings: SettingsDep,
    user: CurrentUser,
    file: UploadFile,
    track: Annotated[str, Form()],
    method_name: Annotated[str, Form()],
    format: Annotated[str, Form()] = "tum",
    description: Annotated[str, Form()] = "",
    setting: Annotated[str, Form()] = "",
    runtime_s: Annotated[float | None, Form()] = None,
    hardware: Annotated[str, Form()] = "",
    paper_url: Annotated[str, Form()] = "",
    code_url: Annotated[str, Form()] = "",
    monocular: Annotated[bool | None, Form(description="scale-free method (Sim(3) on mapping)")] = None,
    anonymous: Annotated[bool, Form()] = False,
    baseline: Annotated[bool, Form(description="admins only: mark as a baseline")] = False,
) -> SubmissionAccepted:
    """Upload results (zip of `<session>.txt`, or one file for a one-session track). The row and the
    file are committed before the scoring task is sent; poll `url` for the status."""
    if baseline and not user.is_admin:
        raise Forbidden("only admins can mark a submission as a baseline", code="admin_required")
    form = SubmissionCreate(
        track=track,
        method_name=method_name,
        format=format,
        description=description,
        setting=setting,
        runtime_s=runtime_s,
        hardware=hardware,
        paper_url=paper_url,
        code_url=code_url,
        monocular=monocular,
        anonymous=anonymous,
    )
    created = service.create_submission(
        db, tasks, settings, user, form, file.file, file.filename or "upload", is_baseline=baseline
    )
    for key, value in created.quota.headers().items():
        response.headers[key] = value
    submission = created.submission
    response.headers["Location"] = f"/api/v1/submissions/{submission.id}"
    return SubmissionAccepted(
        id=submission.id,
        status=submission.status,
        url=f"/api/v1/submissions/{submission.id}",
        quota=_quota_read(created.quota),
    )


@router.get("/submissions", response_model=list[SubmissionSummary])
def list_my_submissions(
    db: SessionDep, user: CurrentUser, track: Annotated[str | None, Query()] = None
) -> list[SubmissionSummary]:
    out = []
    for submission in service.list_mine(db, user, track=track):
        aggregate, _ = service.results_of(db, submission)
        out.append(
            SubmissionSummary(
                id=submission.id,
                status=submission.status,
                track=submission.track.name,
                method_name=submission.method.name,
                published=submission.published,
                created_at=submission.created_at,
                finished_at=submission.finished_at,
                rank_value=aggregate.rank_value if aggregate is not None else None,
                complete=aggregate.complete if aggregate is not None else None,
            )
        )
    return out


@router.get("/submissions/{submission_id}", response_model=SubmissionRead)
def read_submission(submission_id: EntityId, db: SessionDep, user: OptionalUser) -> SubmissionRead:
    """Status and, once scored, results; others see it only after the owner publishes it."""
    return submission_read(db, service.get_visible(db, submission_id, user), user)


@router.post("/submissions/{submission_id}/publish", response_model=SubmissionRead)
def publish_submission(submission_id: EntityId, db: SessionDep, user: CurrentUser) -> SubmissionRead:
    return submission_read(db, service.publish(db, submission_id, user), user)


@router.post("/submissions/{submission_id}/unpublish", response_model=SubmissionRead)
def unpublish_submission(submission_id: EntityId, db: SessionDep, user: CurrentUser) -> SubmissionRead:
    return submission_read(db, service.unpublish(db, submission_id, user), user)


@router.post("/submissions/{submission_id}/withdraw", response_model=SubmissionRead)
def withdraw_submission(submission_id: EntityId, db: SessionDep, user: CurrentUser) -> SubmissionRead:
    return submission_read(db, service.withdraw(db, submission_id, user), user)


@router.get("/tracks/{track}/quota", response_model=QuotaRead)
def read_quota(track: str, db: SessionDep, user: CurrentUser) -> QuotaRead:
    """What is left of my quota on a track and when it resets."""
    return _quota_read(service.quota_for(db, user, track))


class MethodRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    setting: str
    monocular: bool
    description: str
    runtime_s: float | None
    hardware: str
    paper_url: str
    code_url: str


@router.get("/methods", response_model=list[MethodRead], tags=["methods"])
def list_my_methods(db: SessionDep, user: CurrentUser) -> list[MethodRead]:
    return [MethodRead.model_validate(m) for m in MethodRepository(db).of_user(user.id)]


@router.get("/methods/{method_id}", response_model=MethodRead, tags=["methods"])
def read_method(method_id: EntityId, db: SessionDep, user: OptionalUser) -> MethodRead:
    """A method is visible to its owner and, once one of its submissions is published, to everyone."""
    method = MethodRepository(db).get(method_id)
    if method is None:
        raise SubmissionNotFound(f"no method {method_id}", code="method_not_found")
    owner = user is not None and (user.is_admin or user.id == method.user_id)
    if not owner:
        now = utcnow()
        public = [s for s in SubmissionRepository(db).of_user(method.user_id) if s.method_id == method.id]
        if not any(service.is_public(s, now) and not s.anonymous for s in public):
            raise SubmissionNotFound(f"no method {method_id}", code="method_not_found")
    return MethodRead.model_validate(method)


@router.patch("/methods/{method_id}", response_model=MethodRead, tags=["methods"])
def update_method(method_id: EntityId, body: MethodUpdate, db: SessionDep, user: CurrentUser) -> MethodRead:
    method = MethodRepository(db).get(method_id)
    if method is None or method.user_id != user.id:
        raise SubmissionNotFound(f"you have no method {method_id}", code="method_not_found")
    for key, value in body.model_dump(exclude_unset=True).items():
        if value is not None:
            setattr(method, key, value)
    return MethodRead.model_validate(method)


class ModerationUpdate(BaseModel):
    hidden: bool | None = None
    flagged: bool | None = None
    verified: bool | None = None
    is_baseline: bool | None = None


@router.post("/admin/submissions/{submission_id}", response_model=SubmissionRead, tags=["admin"])
def moderate_submission(
    submission_id: EntityId, body: ModerationUpdate, db: SessionDep, admin: AdminUser
) -> SubmissionRead:
    """Admins: hide, flag, verify or mark a submission as a baseline."""
    flags = {k: v for k, v in body.model_dump().items() if v is not None}
    return submission_read(db, service.moderate(db, submission_id, admin, flags), admin)


class RescoreRequest(BaseModel):
    track: Name | None = Field(default=None, max_length=100)
    force: bool = False


class RescoreQueued(BaseModel):
    queued: list[int]


@router.post("/admin/rescore", response_model=RescoreQueued, tags=["admin"])
def rescore(body: RescoreRequest, db: SessionDep, tasks: TasksDep, admin: AdminUser) -> RescoreQueued:
    """Admins: re-score entries lacking results for the current ground-truth and scorer versions."""
    return RescoreQueued(queued=service.request_rescore(db, tasks, track=body.track, force=body.force))


class QueueStatusRead(BaseModel):
    submissions: dict[str, int]
    finished_last_hour: int
    finished_last_day: int


@router.get("/status", response_model=QueueStatusRead, tags=["health"])
def read_status(db: SessionDep) -> QueueStatusRead:
    """Queue depth per status and recent throughput (workers alive: see /health)."""
    return QueueStatusRead.model_validate(service.queue_status(db))
