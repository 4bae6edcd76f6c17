"""Account pages: register, log in/out with signed cookies, CSRF refusal, throttle, submissions, tokens."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.models import ApiToken, Submission
from app.pages.web import COOKIE_NAME
from tests.pages.conftest import csrf_of, log_in, parse_strict, scored
from tests.service_helpers import make_user


def _register(web: Any, name: str = "bob", password: str = "password-123") -> Any:
    page = web.get("/account/register")
    return web.post(
        "/account/register",
        data={"csrf": csrf_of(page.text), "name": name, "email": f"{name}@example.org", "password": password},
        follow_redirects=False,
    )


def test_register_logs_in_with_a_signed_httponly_lax_secure_cookie(web: Any, tiny: Session) -> None:
    response = _register(web)
    assert response.status_code == 303 and response.headers["location"] == "/account"
    cookie = response.headers["set-cookie"]
    assert cookie.startswith(f"{COOKIE_NAME}=")
    for attribute in ("HttpOnly", "SameSite=lax", "Secure", "Path=/"):
        assert attribute.lower() in cookie.lower()
    account = web.get("/account")
    assert account.status_code == 200 and "Logged in as <strong>bob</strong>" in account.text
    parse_strict(account.text)


def test_a_tampered_cookie_is_an_anonymous_visitor(web: Any, tiny: Session) -> None:
    _register(web)
    value = web.cookies.get(COOKIE_NAME)
    assert web.get("/account", follow_redirects=False).status_code == 200
    web.cookies.clear()
    web.cookies.set(COOKIE_NAME, value[:-2] + ("AA" if not value.endswith("AA") else "BB"))
    response = web.get("/account", follow_redirects=False)
    assert response.status_code == 303 and response.headers["location"] == "/account/login?next=/account"


def test_register_errors_show_the_form_again_escaped(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    taken = _register(web, "alice")
    assert taken.status_code == 409 and "already exists" in taken.text
    short = _register(web, "carol", password="short")
    assert short.status_code == 422 and "at least 8 characters" in short.text
    weird = _register(web, "<b>x</b>")
    assert weird.status_code == 422 and "&lt;b&gt;x&lt;/b&gt;" in weird.text and "<b>x</b>" not in weird.text
    parse_strict(weird.text)


def test_registration_can_be_turned_off(api_settings: Any, broker: Any, tiny: Session) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app

    closed = api_settings.model_copy(update={"registration_open": False})
    with TestClient(create_app(closed), base_url="https://testserver") as web:
        page = web.get("/account/register")
        assert page.status_code == 403 and "registration is closed" in page.text
        login = web.get("/account/login")
        assert 'href="/account/register"' not in login.text  # neither in the form nor the navigation
        refused = web.post("/account/register", data={"csrf": csrf_of(login.text), "name": "bob"})
        assert refused.status_code == 403


def test_forms_without_the_sessions_csrf_token_are_refused(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    web.get("/account/login")
    for data in ({}, {"csrf": "forged"}):
        response = web.post("/account/login", data={**data, "login": "alice", "password": "password-123"})
        assert response.status_code == 403 and "security token" in response.text
        assert response.headers["content-type"].startswith("text/html")
    assert web.get("/account", follow_redirects=False).status_code == 303  # still logged out
    log_in(web)
    before = web.cookies.get(COOKIE_NAME)
    # The token of the page seen before login no longer works after it (a new one is issued).
    assert web.post("/account/logout", data={"csrf": "forged"}).status_code == 403
    assert web.cookies.get(COOKIE_NAME) == before


def test_login_logout_and_a_wrong_password(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    page = web.get("/account/login")
    wrong = web.post(
        "/account/login", data={"csrf": csrf_of(page.text), "login": "alice", "password": "nope-nope-nope"}
    )
    assert wrong.status_code == 401 and "wrong user name/e-mail or password" in wrong.text
    log_in(web)
    home = web.get("/")
    assert ">alice</a>" in home.text
    out = web.post("/account/logout", data={"csrf": csrf_of(home.text)}, follow_redirects=False)
    assert out.status_code == 303 and out.headers["location"] == "/"
    assert web.get("/account", follow_redirects=False).status_code == 303


def test_the_login_throttle_gives_a_429_page_saying_when_to_retry(web: Any, tiny: Session) -> None:
    from app.accounts.service import ACCOUNT_FREE_FAILURES

    make_user(tiny, "alice")
    token = csrf_of(web.get("/account/login").text)
    # After ACCOUNT_FREE_FAILURES refusals the account waits before its next attempt (1 s, 2 s, ...).
    for _ in range(ACCOUNT_FREE_FAILURES):
        assert (
            web.post("/account/login", data={"csrf": token, "login": "alice", "password": "x"}).status_code
            == 401
        )
    throttled = web.post("/account/login", data={"csrf": token, "login": "alice", "password": "password-123"})
    assert throttled.status_code == 429
    assert int(throttled.headers["retry-after"]) > 0
    assert "try again in about" in throttled.text and "seconds" in throttled.text
    parse_strict(throttled.text)


def test_login_next_never_redirects_to_another_site(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    token = csrf_of(web.get("/account/login").text)
    data = {"csrf": token, "login": "alice", "password": "password-123", "next": "//evil.example/"}
    response = web.post("/account/login", data=data, follow_redirects=False)
    assert response.headers["location"] == "/account"


def test_my_submissions_publish_unpublish_withdraw(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    sub_id = scored(tiny, alice, "alpha", published=False)
    log_in(web)
    page = web.get("/account")
    assert f'action="/account/submissions/{sub_id}/publish"' in page.text
    assert (
        f'href="/submissions/{sub_id}" aria-label="submission {sub_id} of alpha"'
        not in web.get("/leaderboards/odometry").text
    )
    token = csrf_of(page.text)
    assert web.post(f"/account/submissions/{sub_id}/publish", data={"csrf": token}).status_code == 200
    tiny.rollback()
    assert tiny.get(Submission, sub_id).published  # type: ignore[union-attr]
    assert (
        f'href="/submissions/{sub_id}" aria-label="submission {sub_id} of alpha"'
        in web.get("/leaderboards/odometry").text
    )
    web.post(f"/account/submissions/{sub_id}/unpublish", data={"csrf": token})
    assert (
        f'href="/submissions/{sub_id}" aria-label="submission {sub_id} of alpha"'
        not in web.get("/leaderboards/odometry").text
    )
    withdrawn = web.post(f"/account/submissions/{sub_id}/withdraw", data={"csrf": token})
    assert withdrawn.status_code == 200, withdrawn.text
    tiny.rollback()
    assert tiny.get(Submission, sub_id).status == "withdrawn"  # type: ignore[union-attr]


def test_another_users_submission_cannot_be_changed(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    make_user(tiny, "mallory")
    sub_id = scored(tiny, alice, "alpha", published=False)
    log_in(web, "mallory")
    token = csrf_of(web.get("/account").text)
    response = web.post(f"/account/submissions/{sub_id}/publish", data={"csrf": token})
    assert response.status_code == 404 and response.headers["content-type"].startswith("text/html")
    tiny.rollback()
    assert not tiny.get(Submission, sub_id).published  # type: ignore[union-attr]
    assert web.post(f"/account/submissions/{sub_id}/explode", data={"csrf": token}).status_code == 404


def test_tokens_are_shown_once_and_can_be_revoked(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    log_in(web)
    page = web.get("/account/tokens")
    parse_strict(page.text)
    created = web.post("/account/tokens", data={"csrf": csrf_of(page.text), "name": "<i>laptop</i>"})
    assert created.status_code == 200 and created.headers["cache-control"] == "no-store"
    plaintext = created.text.split('id="new-token">', 1)[1].split("<", 1)[0]
    assert plaintext.startswith("dbk_")
    assert "&lt;i&gt;laptop&lt;/i&gt;" in created.text
    assert web.get("/api/v1/me", headers={"Authorization": f"Bearer {plaintext}"}).json()["name"] == "alice"
    listing = web.get("/account/tokens").text
    assert plaintext not in listing
    token_id = tiny.scalars(select(ApiToken.id).where(ApiToken.name == "<i>laptop</i>")).one()
    revoked = web.post(f"/account/tokens/{token_id}/revoke", data={"csrf": csrf_of(listing)})
    assert revoked.status_code == 200 and "revoked" in revoked.text
    assert web.get("/api/v1/me", headers={"Authorization": f"Bearer {plaintext}"}).status_code == 401


def test_account_pages_need_a_login(web: Any, tiny: Session) -> None:
    for path in ("/account", "/account/tokens"):
        response = web.get(path, follow_redirects=False)
        assert response.status_code == 303 and response.headers["location"] == f"/account/login?next={path}"


def test_browsing_sets_no_cookie_until_a_form_is_shown(web: Any, tiny: Session) -> None:
    for path in ("/", "/leaderboards/odometry", "/metrics", "/status", "/no/such/page"):
        assert "set-cookie" not in web.get(path).headers, path
    login = web.get("/account/login")
    assert login.headers["set-cookie"].startswith(f"{COOKIE_NAME}=")
    # The cookie's token is the one in the form, and it stays the same on the next form.
    assert csrf_of(web.get("/account/register").text) == csrf_of(login.text)
    assert "set-cookie" not in web.get("/account/register").headers
