"""Account pages: register, log in, log out, my submissions (publish, unpublish, withdraw), API tokens.

Every POST here checks the CSRF token first (`CsrfChecked`) and answers with a redirect (303) on
success, so reloading a result page never repeats an action. Expected failures of a form (a taken
name, a wrong password) show the form again with the message; others become error pages.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Form, Query, Request
from fastapi.responses import HTMLResponse, Response

from app.accounts import service as accounts
from app.accounts.exceptions import InvalidCredentials, InvalidUserData, UserExists
from app.core.deps import EntityId, SessionDep, SettingsDep, apply_audit
from app.core.errors import Forbidden, NotFound
from app.models import User
from app.pages.web import CsrfChecked, PageUser, WebSessionDep, redirect, render
from app.submissions import service as submissions
from app.submissions import views as submission_views

router = APIRouter(prefix="/account", include_in_schema=False)

LOGIN_PATH = "/account/login"
SUBMISSION_ACTIONS = {
    "publish": submissions.publish,
    "unpublish": submissions.unpublish,
    "withdraw": submissions.withdraw,
}


class RegistrationClosed(Forbidden):
    code = "registration_closed"


def _local(next_url: str | None, default: str = "/account") -> str:
    """`next_url` if it is a path on this site (never another host: no open redirect)."""
    if next_url and next_url.startswith("/") and not next_url.startswith(("//", "/\\")):
        return next_url
    return default


def _login_redirect(request: Request) -> Response:
    return redirect(request, f"{LOGIN_PATH}?next={request.url.path}")


@router.get("/register", response_class=HTMLResponse)
def register_form(request: Request, user: PageUser, settings: SettingsDep, _: WebSessionDep) -> Response:
    if not settings.registration_open:
        raise RegistrationClosed("registration is closed on this server; ask its administrator")
    return render(request, "register.html", {"error": None, "name": "", "email": ""}, user=user)


@router.post("/register", dependencies=[CsrfChecked])
def register(
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    session: WebSessionDep,
    name: Annotated[str, Form(max_length=64)] = "",
    email: Annotated[str, Form(max_length=200)] = "",
    password: Annotated[str, Form(max_length=1000)] = "",
) -> Response:
    if not settings.registration_open:
        raise RegistrationClosed("registration is closed on this server; ask its administrator")
    try:
        user = accounts.create_user(db, name.strip(), email.strip(), password)
    except (InvalidUserData, UserExists) as exc:
        context = {"error": exc.detail, "name": name, "email": email}
        return render(request, "register.html", context, status_code=exc.status_code)
    session.log_in(user)
    return redirect(request, "/account")


@router.get("/login", response_class=HTMLResponse)
def login_form(
    request: Request,
    user: PageUser,
    settings: SettingsDep,
    _: WebSessionDep,
    next: Annotated[str | None, Query(max_length=500)] = None,
) -> Response:
    context = {"error": None, "login": "", "next": _local(next), "registration": settings.registration_open}
    return render(request, "login.html", context, user=user)


@router.post("/login", dependencies=[CsrfChecked])
def login(
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    session: WebSessionDep,
    login: Annotated[str, Form(max_length=200)] = "",
    password: Annotated[str, Form(max_length=1000)] = "",
    next: Annotated[str, Form(max_length=500)] = "/account",
) -> Response:
    try:
        address = request.client.host if request.client is not None else None
        user = accounts.authenticate(db, login, password, address=address)
    except InvalidCredentials as exc:
        # The failure counts towards the login throttle: the API stores these audit rows after its
        # rollback; this request commits normally (it wrote nothing else), so they go in with it.
        apply_audit(db, exc.audit)
        context = {
            "error": exc.detail,
            "login": login,
            "next": _local(next),
            "registration": settings.registration_open,
        }
        return render(request, "login.html", context, status_code=401)
    session.log_in(user)
    return redirect(request, _local(next))


@router.post("/logout", dependencies=[CsrfChecked])
def logout(request: Request, session: WebSessionDep) -> Response:
    session.log_out()
    return redirect(request, "/")


@router.get("", response_class=HTMLResponse)
def my_account(request: Request, db: SessionDep, user: PageUser) -> Response:
    """My submissions with their actions."""
    if user is None:
        return _login_redirect(request)
    mine = submission_views.my_submissions(db, user)
    return render(request, "account.html", {"submissions": mine}, user=user)


@router.post("/submissions/{submission_id}/{action}", dependencies=[CsrfChecked])
def submission_action(
    request: Request, submission_id: EntityId, action: str, db: SessionDep, user: PageUser
) -> Response:
    if user is None:
        return _login_redirect(request)
    act = SUBMISSION_ACTIONS.get(action)
    if act is None:
        raise NotFound(f"no action {action!r} (actions: {', '.join(SUBMISSION_ACTIONS)})")
    act(db, submission_id, user)
    return redirect(request, "/account")


def _tokens_page(request: Request, db: SessionDep, user: User, created: str | None) -> HTMLResponse:
    return render(
        request,
        "tokens.html",
        {"tokens": accounts.list_tokens(db, user), "created": created},
        user=user,
    )


@router.get("/tokens", response_class=HTMLResponse)
def tokens(request: Request, db: SessionDep, user: PageUser) -> Response:
    if user is None:
        return _login_redirect(request)
    return _tokens_page(request, db, user, None)


@router.post("/tokens", dependencies=[CsrfChecked])
def create_token(
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    user: PageUser,
    name: Annotated[str, Form(max_length=100)] = "",
    lifetime_days: Annotated[int | None, Form(ge=1, le=3650)] = None,
) -> Response:
    """A new token, shown on this response only (it is stored hashed)."""
    if user is None:
        return _login_redirect(request)
    created = accounts.create_token(
        db, user, name or "web", lifetime_days=lifetime_days or settings.token_lifetime_days
    )
    page = _tokens_page(request, db, user, created.plaintext)
    page.headers["Cache-Control"] = "no-store"
    return page


@router.post("/tokens/{token_id}/revoke", dependencies=[CsrfChecked])
def revoke_token(request: Request, token_id: EntityId, db: SessionDep, user: PageUser) -> Response:
    if user is None:
        return _login_redirect(request)
    accounts.revoke_token(db, user, token_id)
    return redirect(request, "/account/tokens")
