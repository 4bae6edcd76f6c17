"""The upload form `/submit` and the submission page `/submissions/{id}`.

The form calls the same service as `POST /api/v1/submissions`; a refused upload (bad archive, quota)
is the same error, shown as a page with the message naming the file and line. The submission page
reloads itself every few seconds (`<meta http-equiv="refresh">`, so without JavaScript too) until
the submission reaches a final state. A private submission is a 404 for anyone but its owner and
admins, exactly as in the API (`get_visible`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from fastapi import APIRouter, Request, UploadFile
from fastapi.responses import HTMLResponse, Response

from app.benchmarks.endpoints import benchmark_read
from app.benchmarks.metrics import SESSION_COLUMNS, Column
from app.core.deps import EntityId, SessionDep, SettingsDep, TasksDep
from app.core.http import cached_bytes
from app.pages.web import CsrfChecked, PageUser, WebSessionDep, redirect, render
from app.submissions import service as submissions
from app.submissions import views as submission_views
from app.submissions.endpoints import list_my_methods
from app.submissions.forms import UploadForm

router = APIRouter(include_in_schema=False)

FORMATS = ("tum", "kitti", "euroc", "drive")
FINAL_STATUSES = frozenset({"scored", "rejected", "failed", "cancelled", "withdrawn"})
REFRESH_S = 3


@router.get("/submit", response_class=HTMLResponse)
def submit_form(request: Request, db: SessionDep, user: PageUser, _: WebSessionDep) -> Response:
    """The form, with what is left of the quota on each track and when it resets."""
    if user is None:
        return redirect(request, "/account/login?next=/submit")
    benchmark = benchmark_read(db)
    quotas = {t.name: submissions.quota_for(db, user, t.name) for t in benchmark.tracks}
    return render(
        request,
        "submit.html",
        {
            "tracks": benchmark.tracks,
            "quotas": quotas,
            "methods": list_my_methods(db, user),
            "formats": FORMATS,
            "gt_version": benchmark.gt_version,
        },
        user=user,
    )


@router.post("/submit", dependencies=[CsrfChecked])
def submit(
    request: Request,
    db: SessionDep,
    tasks: TasksDep,
    settings: SettingsDep,
    user: PageUser,
    file: UploadFile,
    form: UploadForm,
) -> Response:
    if user is None:
        return redirect(request, "/account/login?next=/submit")
    created = submissions.create_submission(
        db, tasks, settings, user, form, file.file, file.filename or "upload"
    )
    return redirect(request, f"/submissions/{created.submission.id}")


@router.get("/submissions/{submission_id}", response_class=HTMLResponse)
def submission_page(
    request: Request, submission_id: EntityId, db: SessionDep, user: PageUser, _: WebSessionDep
) -> HTMLResponse:
    """Status until scored (refreshing), then the results per session and the history of versions."""
    view = submission_views.submission_view(db, submission_id, user)
    final = view.status in FINAL_STATUSES
    columns, rows = session_table(view.results.sessions if view.results else {})
    return render(
        request,
        "submission.html",
        {
            "s": view,
            "refresh_s": None if final else REFRESH_S,
            "columns": columns,
            "gt_version": view.results.gt_version if view.results else None,
            "rows": rows,
            "mine": user is not None and (user.is_admin or view.owner == user.name),
            "figure_groups": figure_groups(view.figures),
        },
        user=user,
    )


@router.get("/submissions/{submission_id}/figures/{figure_id}")
def figure(
    request: Request, submission_id: EntityId, figure_id: EntityId, db: SessionDep, user: PageUser
) -> Response:
    """A stored figure for the browser (the session cookie), with the API's visibility and caching."""
    image = submission_views.figure_image(db, submission_id, figure_id, user)
    return cached_bytes(request, image.content, media_type="image/png", etag=image.etag, public=image.public)


def session_table(
    sessions: Mapping[str, Mapping[str, Any]],
) -> tuple[list[Column], list[tuple[str, Mapping[str, Any], list[Any]]]]:
    """The per-session columns that have a value in some session, and (session, result, values) rows."""
    known: dict[str, Column] = {}
    for columns in SESSION_COLUMNS.values():
        for column in columns:
            known.setdefault(column.key, column)
    present = [c for c in known.values() if any(c.value(result) is not None for result in sessions.values())]
    rows = [(name, result, [c.value(result) for c in present]) for name, result in sessions.items()]
    return present, rows


def figure_groups(
    figures: Sequence[submission_views.FigureView],
) -> list[tuple[str, list[submission_views.FigureView]]]:
    """The figures grouped by session, in the order listed (track order, then drawing order)."""
    groups: dict[str, list[submission_views.FigureView]] = {}
    for figure in figures:
        groups.setdefault(figure.session, []).append(figure)
    return list(groups.items())
