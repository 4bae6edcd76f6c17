"""Admin pages `/admin`: every submission (private ones too) in a paginated table filtered by
status, track and the flagged mark, with the moderation actions (hide, flag, verify, mark as
baseline, and their undoing) and re-scoring of a track or one submission.

The forms call the services behind the admin API (`views.moderate_submission`,
`service.request_rescore`), so each action is checked and audited exactly as there: a moderation
writes its rule event naming the admin, a re-score its `rescore` event per submission. A visitor
who is not logged in gets the 404 page (the admin pages do not announce themselves), a logged-in
non-admin the 403 page.
"""

from __future__ import annotations

from typing import Annotated
from urllib.parse import urlencode

from fastapi import APIRouter, Form, Query, Request
from fastapi.responses import HTMLResponse, Response

from app.accounts.service import require_admin
from app.benchmarks.endpoints import benchmark_read
from app.core.deps import EntityId, SessionDep, TasksDep
from app.core.errors import NotFound
from app.models import User
from app.pages.web import CsrfChecked, PageUser, WebSessionDep, redirect, render
from app.submissions import service as submissions
from app.submissions import views as submission_views

router = APIRouter(prefix="/admin", include_in_schema=False)

#: Page action -> (moderation flag, value, what the notice says).
ACTIONS: dict[str, tuple[str, bool, str]] = {
    "hide": ("hidden", True, "hidden"),
    "unhide": ("hidden", False, "shown again"),
    "flag": ("flagged", True, "flagged"),
    "unflag": ("flagged", False, "unflagged"),
    "verify": ("verified", True, "verified"),
    "unverify": ("verified", False, "no longer verified"),
    "baseline": ("is_baseline", True, "marked as a baseline"),
    "unbaseline": ("is_baseline", False, "no longer a baseline"),
}


def _admin(user: User | None) -> User:
    if user is None:
        raise NotFound("Not Found")
    require_admin(user)
    return user


def _back(back: str, notice: str) -> str:
    """The admin table the form came from (never another site), with a notice to show."""
    path = back if back.startswith("/admin") and not back.startswith("/admin/") else "/admin"
    return f"{path}{'&' if '?' in path else '?'}{urlencode({'notice': notice})}"


@router.get("", response_class=HTMLResponse)
def admin_page(
    request: Request,
    db: SessionDep,
    user: PageUser,
    _: WebSessionDep,
    status: Annotated[str | None, Query(max_length=20)] = None,
    track: Annotated[str | None, Query(max_length=100)] = None,
    flagged: Annotated[str | None, Query(max_length=5)] = None,
    page: Annotated[int, Query(ge=1, le=100_000)] = 1,
    notice: Annotated[str | None, Query(max_length=300)] = None,
) -> HTMLResponse:
    admin = _admin(user)
    flagged_only = {"yes": True, "no": False}.get(flagged or "")
    view = submission_views.moderation_page(
        db, admin, status=status or None, track=track or None, flagged=flagged_only, page=page
    )
    filters = {"status": status or "", "track": track or "", "flagged": flagged or ""}
    here = "/admin?" + urlencode({**{k: v for k, v in filters.items() if v}, "page": page})
    return render(
        request,
        "admin.html",
        {
            "view": view,
            "filters": filters,
            "query": urlencode({k: v for k, v in filters.items() if v}),
            "here": here,
            "tracks": benchmark_read(db).tracks,
            "actions": ACTIONS,
            "notice": notice,
        },
        user=admin,
    )


@router.post("/submissions/{submission_id}/{action}", dependencies=[CsrfChecked])
def moderate(
    request: Request,
    submission_id: EntityId,
    action: str,
    db: SessionDep,
    user: PageUser,
    back: Annotated[str, Form(max_length=500)] = "/admin",
) -> Response:
    admin = _admin(user)
    if action not in ACTIONS:
        raise NotFound(f"no action {action!r} (actions: {', '.join(ACTIONS)})")
    flag, value, said = ACTIONS[action]
    submission_views.moderate_submission(db, submission_id, admin, {flag: value})
    return redirect(request, _back(back, f"submission {submission_id} {said}"))


@router.post("/rescore", dependencies=[CsrfChecked])
def rescore(
    request: Request,
    db: SessionDep,
    tasks: TasksDep,
    user: PageUser,
    track: Annotated[str, Form(max_length=100)] = "",
    submission_id: Annotated[int | None, Form(ge=1, le=2**31 - 1)] = None,
    force: Annotated[bool, Form()] = False,
    back: Annotated[str, Form(max_length=500)] = "/admin",
) -> Response:
    """Re-score one submission (always, whatever results it has) or a track's entries lacking
    current results (`force`: all of them)."""
    admin = _admin(user)
    queued = submissions.request_rescore(
        db,
        tasks,
        track=track or None,
        submission_id=submission_id,
        force=force or submission_id is not None,
    )
    what = f"submission {submission_id}" if submission_id else (f"track {track}" if track else "every track")
    return redirect(request, _back(back, f"re-score of {what}: {len(queued)} queued ({admin.name})"))
