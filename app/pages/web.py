"""What every page shares: the templates, the signed session cookie, CSRF tokens and `render()`.

The session is a cookie signed with `SECRET_KEY` (itsdangerous, timestamped): `{"uid": user id or
None, "csrf": token}`. It is HttpOnly and SameSite=Lax, and Secure outside development. Every form
carries the session's CSRF token in a hidden `csrf` field; a POST whose field does not match the
cookie's token is refused with 403 (`CsrfRefused`) before any handler code runs. Logging in issues
a fresh token, so a token seen before login is worthless after it.

Templates and the stylesheet live in the repository's top-level `templates/` and `static/`
folders, found relative to this file as `app.core.migrations` finds `migrations/` (so an editable
install, the Docker image and a checkout all work).
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from fastapi import Depends, Form, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from fastapi.templating import Jinja2Templates
from itsdangerous import BadSignature, URLSafeTimedSerializer

from app.accounts import service as accounts
from app.core.deps import SessionDep, SettingsDep
from app.core.errors import Forbidden
from app.core.settings import Environment, Settings
from app.models import User
from app.scoring import SCORER_VERSION

ROOT = Path(__file__).resolve().parents[2]
TEMPLATES_DIR = ROOT / "templates"
STATIC_DIR = ROOT / "static"
COOKIE_NAME = "drivebench_session"
_SALT = "drivebench.web-session"

CONTENT_SECURITY_POLICY = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "form-action 'self'; frame-ancestors 'none'; base-uri 'none'; object-src 'none'"
)
"""No inline script or style anywhere: pages work without JavaScript and the stylesheet is a file."""


def fmt_number(value: float) -> str:
    """A metric for a table: 4 significant digits (one decimal from 1000 up), integers as they are,
    an exponent only below 0.001 or from a million up."""
    if isinstance(value, int):
        return str(value)
    if value != value:  # NaN
        return "NaN"
    if value == 0:
        return "0"
    if abs(value) < 1e-3 or abs(value) >= 1e6:
        return f"{value:.3e}"
    if abs(value) >= 1000:
        return f"{value:.1f}"
    return f"{value:.4g}"


def fmt_duration(seconds: float) -> str:
    """A wait for people: "0.84 s", "12.3 s", "4 min 05 s", "2 h 03 min"."""
    if seconds < 10:
        return f"{seconds:.2f} s"
    if seconds < 60:
        return f"{seconds:.1f} s"
    whole = round(seconds)
    if whole < 3600:
        return f"{whole // 60} min {whole % 60:02d} s"
    return f"{whole // 3600} h {whole % 3600 // 60:02d} min"


def web_url(value: str | None) -> str:
    """`value` when it is an http(s) URL a link may point to, else "" (never `javascript:` or
    `data:`: owners type these URLs, and a link to them would run script on a click)."""
    if value and value.lower().startswith(("https://", "http://")) and not any(c.isspace() for c in value):
        return value
    return ""


def _static_version() -> str:
    """A digest of the stylesheet, appended to its URL so a changed file is fetched despite caching."""
    style = STATIC_DIR / "style.css"
    return hashlib.sha256(style.read_bytes()).hexdigest()[:12] if style.is_file() else "0"


templates = Jinja2Templates(directory=str(TEMPLATES_DIR))
templates.env.filters["fmt_number"] = fmt_number
templates.env.filters["web_url"] = web_url
templates.env.filters["duration"] = fmt_duration
templates.env.globals["static_version"] = _static_version()


class CsrfRefused(Forbidden):
    code = "csrf_refused"


@dataclass
class WebSession:
    """The decoded session cookie. `changed`: the response must set it again; `fresh`: a visitor
    without a (valid) cookie, who gets one only when a page shows them a form (`csrf_shown`), so
    browsing the public pages sets no cookie at all."""

    user_id: int | None
    csrf: str
    changed: bool = False
    fresh: bool = False
    csrf_shown: bool = False

    @property
    def must_be_stored(self) -> bool:
        return self.changed or (self.fresh and self.csrf_shown)

    def log_in(self, user: User) -> None:
        self.user_id = user.id
        self.csrf = secrets.token_urlsafe(32)
        self.changed = True

    def log_out(self) -> None:
        self.user_id = None
        self.csrf = secrets.token_urlsafe(32)
        self.changed = True


def _serializer(settings: Settings) -> URLSafeTimedSerializer:
    return URLSafeTimedSerializer(settings.secret_key, salt=_SALT)


def get_web_session(request: Request, settings: SettingsDep) -> WebSession:
    """The request's session (decoded once per request); a new anonymous one when absent or invalid."""
    cached = getattr(request.state, "web_session", None)
    if isinstance(cached, WebSession):
        return cached
    session = WebSession(user_id=None, csrf=secrets.token_urlsafe(32), fresh=True)
    raw = request.cookies.get(COOKIE_NAME)
    if raw:
        try:
            data = _serializer(settings).loads(raw, max_age=settings.session_lifetime_days * 86400)
        except BadSignature:  # also an expired signature (SignatureExpired is a subclass)
            data = None
        if isinstance(data, dict) and isinstance(data.get("csrf"), str):
            uid = data.get("uid")
            session = WebSession(user_id=uid if isinstance(uid, int) else None, csrf=data["csrf"])
    request.state.web_session = session
    return session


WebSessionDep = Annotated[WebSession, Depends(get_web_session)]


def get_page_user(session: WebSessionDep, db: SessionDep) -> User | None:
    """The logged-in user of the session cookie, or None."""
    if session.user_id is None:
        return None
    user = accounts.active_user(db, session.user_id)
    if user is None:
        session.log_out()
    return user


PageUser = Annotated[User | None, Depends(get_page_user)]


def check_csrf(session: WebSessionDep, csrf: Annotated[str, Form()] = "") -> None:
    """Refuse a form whose `csrf` field is not this session's token (403)."""
    if not csrf or not hmac.compare_digest(csrf.encode(), session.csrf.encode()):
        raise CsrfRefused(
            "the form's security token is missing or stale: reload the page and send the form again"
        )


CsrfChecked = Depends(check_csrf)


def _finish(response: Response, request: Request) -> None:
    settings: Settings = request.app.state.settings
    session = getattr(request.state, "web_session", None)
    if isinstance(session, WebSession) and session.must_be_stored:
        response.set_cookie(
            COOKIE_NAME,
            _serializer(settings).dumps({"uid": session.user_id, "csrf": session.csrf}),
            max_age=settings.session_lifetime_days * 86400,
            httponly=True,
            samesite="lax",
            secure=settings.environment != Environment.DEVELOPMENT,
            path="/",
        )
    response.headers["Content-Security-Policy"] = CONTENT_SECURITY_POLICY
    response.headers.setdefault("X-Content-Type-Options", "nosniff")
    response.headers.setdefault("Referrer-Policy", "same-origin")


class _CsrfField:
    """The session's CSRF token for a template; rendering it marks the session to be stored."""

    def __init__(self, session: WebSession) -> None:
        self.session = session

    def __html__(self) -> str:  # markupsafe calls this when the template prints the token
        self.session.csrf_shown = True
        return self.session.csrf

    __str__ = __html__


def render(
    request: Request,
    template: str,
    context: dict[str, Any] | None = None,
    *,
    user: User | None = None,
    status_code: int = 200,
    headers: dict[str, str] | None = None,
) -> HTMLResponse:
    """`template` rendered with `context` plus what the layout needs (user, CSRF token, versions)."""
    session = getattr(request.state, "web_session", None)
    settings: Settings = request.app.state.settings
    full = {
        "user": user,
        "registration_open": settings.registration_open,
        "csrf": _CsrfField(session) if isinstance(session, WebSession) else "",
        "scorer_version": SCORER_VERSION,
        "gt_version": None,
        **(context or {}),
    }
    response = templates.TemplateResponse(request, template, full, status_code=status_code, headers=headers)
    _finish(response, request)
    return response


def redirect(request: Request, url: str) -> RedirectResponse:
    """303 See Other to `url` (after a form), carrying the session cookie if it changed."""
    response = RedirectResponse(url, status_code=303)
    _finish(response, request)
    return response
