"""/api/v1/submissions, /api/v1/methods and /api/v1/tracks/{track}/quota."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Form, Query, Request, Response, UploadFile, status

from app.accounts.dependencies import AdminUser, CurrentUser, OptionalUser
from app.core.deps import EntityId, SessionDep, SettingsDep, TasksDep
from app.core.errors import Forbidden
from app.core.http import cached_bytes, public_json
from app.submissions import service, views
from app.submissions.forms import UploadForm
from app.submissions.quota import QuotaStatus
from app.submissions.schemas import (
    FigureRead,
    MethodRead,
    MethodUpdate,
    ModerationUpdate,
    QueueStatusRead,
    QuotaRead,
    RescoreQueued,
    RescoreRequest,
    ResultsRead,
    SubmissionAccepted,
    SubmissionRead,
    SubmissionSummary,
)

router = APIRouter(tags=["submissions"])


# ---- rendering views as API schemas --------------------------------------------------------------


def _quota_read(quota: QuotaStatus) -> QuotaRead:
    return QuotaRead.model_validate(quota, from_attributes=True)


def _submission_read(view: views.SubmissionView) -> SubmissionRead:
    results = view.results
    return SubmissionRead(
        id=view.id,
        status=view.status,
        error=view.error,
        track=view.track,
        method_name=view.method_name,
        format=view.format,
        owner=view.owner,
        anonymous=view.anonymous,
        published=view.published,
        is_baseline=view.is_baseline,
        attempts=view.attempts,
        created_at=view.created_at,
        queued_at=view.queued_at,
        started_at=view.started_at,
        finished_at=view.finished_at,
        results=ResultsRead.model_validate(results, from_attributes=True) if results is not None else None,
        history=[
            {
                "gt_version": older.gt_version,
                "scorer_version": older.scorer_version,
                "complete": older.complete,
                "rank_value": older.rank_value,
                "created_at": older.created_at.isoformat(),
            }
            for older in view.history
        ],
        figures=[FigureRead.model_validate(f, from_attributes=True) for f in view.figures],
    )


# ---- submissions ---------------------------------------------------------------------------------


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
    form: UploadForm,
    baseline: Annotated[bool, Form(description="admins only: mark as a baseline")] = False,
) -> SubmissionAccepted:
    """Upload results (zip of `<session>.txt`, or one file for a one-session track). The row and the
    file are committed before the scoring task is sent; poll `url` for the status."""
    if baseline and not user.is_admin:
        raise Forbidden("only admins can mark a submission as a baseline", code="admin_required")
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
    """My newest 200 submissions (of one track, or all), newest first."""
    return [
        SubmissionSummary.model_validate(row, from_attributes=True)
        for row in views.my_submissions(db, user, track=track)
    ]


@router.get("/submissions/{submission_id}", response_model=SubmissionRead)
def read_submission(submission_id: EntityId, db: SessionDep, user: OptionalUser) -> SubmissionRead:
    """Status and, once scored, results; others see it only after the owner publishes it."""
    return _submission_read(views.submission_view(db, submission_id, user))


@router.get(
    "/submissions/{submission_id}/figures/{figure_id}",
    response_class=Response,
    responses={
        200: {"content": {"image/png": {}}, "description": "the PNG"},
        304: {"description": "not modified (If-None-Match)"},
        404: {"description": "no such figure, or a submission the caller may not see"},
    },
)
def read_figure(
    request: Request, submission_id: EntityId, figure_id: EntityId, db: SessionDep, user: OptionalUser
) -> Response:
    """A figure of a submission's results; private until published, exactly like the submission."""
    image = views.figure_image(db, submission_id, figure_id, user)
    return cached_bytes(request, image.content, media_type="image/png", etag=image.etag, public=image.public)


@router.post("/submissions/{submission_id}/publish", response_model=SubmissionRead)
def publish_submission(submission_id: EntityId, db: SessionDep, user: CurrentUser) -> SubmissionRead:
    return _submission_read(views.publish_submission(db, submission_id, user))


@router.post("/submissions/{submission_id}/unpublish", response_model=SubmissionRead)
def unpublish_submission(submission_id: EntityId, db: SessionDep, user: CurrentUser) -> SubmissionRead:
    return _submission_read(views.unpublish_submission(db, submission_id, user))


@router.post("/submissions/{submission_id}/withdraw", response_model=SubmissionRead)
def withdraw_submission(submission_id: EntityId, db: SessionDep, user: CurrentUser) -> SubmissionRead:
    return _submission_read(views.withdraw_submission(db, submission_id, user))


@router.get("/tracks/{track}/quota", response_model=QuotaRead)
def read_quota(track: str, db: SessionDep, user: CurrentUser) -> QuotaRead:
    """What is left of my quota on a track and when it resets."""
    return _quota_read(service.quota_for(db, user, track))


# ---- methods -------------------------------------------------------------------------------------


@router.get("/methods", response_model=list[MethodRead], tags=["methods"])
def list_my_methods(db: SessionDep, user: CurrentUser) -> list[MethodRead]:
    return [MethodRead.model_validate(m, from_attributes=True) for m in views.my_methods(db, user)]


@router.get("/methods/{method_id}", response_model=MethodRead, tags=["methods"])
def read_method(method_id: EntityId, db: SessionDep, user: OptionalUser) -> MethodRead:
    """A method is visible to its owner and, once one of its submissions is published, to everyone."""
    return MethodRead.model_validate(views.method_view(db, method_id, user), from_attributes=True)


@router.patch("/methods/{method_id}", response_model=MethodRead, tags=["methods"])
def update_method(method_id: EntityId, body: MethodUpdate, db: SessionDep, user: CurrentUser) -> MethodRead:
    changed = views.update_method(db, method_id, user, body.model_dump(exclude_unset=True))
    return MethodRead.model_validate(changed, from_attributes=True)


# ---- admin and status ----------------------------------------------------------------------------


@router.post("/admin/submissions/{submission_id}", response_model=SubmissionRead, tags=["admin"])
def moderate_submission(
    submission_id: EntityId, body: ModerationUpdate, db: SessionDep, admin: AdminUser
) -> SubmissionRead:
    """Admins: hide, flag, verify or mark a submission as a baseline."""
    flags = {k: v for k, v in body.model_dump().items() if v is not None}
    return _submission_read(views.moderate_submission(db, submission_id, admin, flags))


@router.post("/admin/rescore", response_model=RescoreQueued, tags=["admin"])
def rescore(body: RescoreRequest, db: SessionDep, tasks: TasksDep, admin: AdminUser) -> RescoreQueued:
    """Admins: re-score entries lacking results for the current ground-truth and scorer versions."""
    return RescoreQueued(queued=service.request_rescore(db, tasks, track=body.track, force=body.force))


@router.get("/status", response_model=QueueStatusRead, tags=["health"])
def read_status(request: Request, db: SessionDep) -> Response:
    """Queue depth per status and recent throughput (workers alive: see /health); counts only, the
    same for every reader."""
    return public_json(
        request,
        lambda: QueueStatusRead.model_validate(views.queue_status(db), from_attributes=True),
        public=True,
    )
