"""Method pages `/methods/{id}` and the owner's "my methods" page `/account/methods` (edit metadata).

The method page shows the method's metadata, its citation (the owner's BibTeX entry, else a
generated @misc one) in a `<pre>` with a copy button that `static/copy.js` adds (the page works
without it), its places on the public boards and the history of its submissions and re-scorings
(`app.leaderboard.methods.method_page`). A method nobody may see yet is a 404, as in the API.

"My methods" edits go through the API's schema (`MethodUpdate`, the strict BibTeX check included)
and the API's service call (`views.update_method`), so both refuse the same values with the same
message; a refused edit shows the form again with the message and the typed values.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Form, Request
from fastapi.responses import HTMLResponse, Response
from pydantic import ValidationError

from app.core.deps import EntityId, SessionDep
from app.leaderboard.methods import method_page
from app.pages.submit import figure_groups
from app.pages.web import CsrfChecked, PageUser, WebSessionDep, redirect, render
from app.submissions import views as submission_views
from app.submissions.schemas import MethodUpdate

router = APIRouter(include_in_schema=False)


def _problem(exc: ValidationError) -> str:
    """The first refusal as `field: message` (pydantic's "Value error, " prefix dropped)."""
    error = exc.errors()[0]
    where = ".".join(str(p) for p in error.get("loc", ())) or "form"
    return f"{where}: {str(error.get('msg', 'invalid')).removeprefix('Value error, ')}"


@router.get("/methods/{method_id}", response_class=HTMLResponse)
def method(
    request: Request, method_id: EntityId, db: SessionDep, user: PageUser, _: WebSessionDep
) -> HTMLResponse:
    view = method_page(db, method_id, user)
    # The plots of the method's best place on each track: one submission view per track, whatever
    # the number of its submissions.
    best: dict[str, Any] = {}
    for place in view.places:
        if place.track not in best or place.rank < best[place.track].rank:
            best[place.track] = place
    plots = [
        (place, groups)
        for place in best.values()
        if (groups := figure_groups(submission_views.submission_figures(db, place.submission_id, user)))
    ]
    return render(request, "method.html", {"m": view.method, "page": view, "plots": plots}, user=user)


def _my_methods(
    request: Request,
    db: SessionDep,
    user: Any,
    *,
    error: str | None = None,
    failed: dict[str, Any] | None = None,
) -> HTMLResponse:
    methods = submission_views.my_methods(db, user)
    return render(
        request,
        "my_methods.html",
        {
            "methods": methods,
            "error": error,
            "failed": failed or {},
            "saved": request.query_params.get("saved"),
        },
        user=user,
        status_code=422 if error else 200,
    )


@router.get("/account/methods", response_class=HTMLResponse)
def my_methods(request: Request, db: SessionDep, user: PageUser, _: WebSessionDep) -> Response:
    if user is None:
        return redirect(request, "/account/login?next=/account/methods")
    return _my_methods(request, db, user)


@router.post("/account/methods/{method_id}", dependencies=[CsrfChecked])
def edit_method(
    request: Request,
    method_id: EntityId,
    db: SessionDep,
    user: PageUser,
    setting: Annotated[str, Form()] = "",
    monocular: Annotated[bool, Form()] = False,
    description: Annotated[str, Form()] = "",
    runtime_s: Annotated[str, Form()] = "",
    hardware: Annotated[str, Form()] = "",
    paper_url: Annotated[str, Form()] = "",
    code_url: Annotated[str, Form()] = "",
    bibtex: Annotated[str, Form()] = "",
) -> Response:
    """Save the form's metadata (an empty runtime keeps the one stored)."""
    if user is None:
        return redirect(request, "/account/login?next=/account/methods")
    typed = {
        "setting": setting.strip(),
        "monocular": monocular,
        "description": description,
        "runtime_s": runtime_s.strip() or None,
        "hardware": hardware.strip(),
        "paper_url": paper_url.strip(),
        "code_url": code_url.strip(),
        "bibtex": bibtex,
    }
    try:
        changes = MethodUpdate.model_validate(typed)
    except ValidationError as exc:
        return _my_methods(request, db, user, error=_problem(exc), failed={"id": method_id, **typed})
    submission_views.update_method(db, method_id, user, changes.model_dump(exclude_unset=True))
    return redirect(request, f"/account/methods?saved={method_id}#method-{method_id}")
