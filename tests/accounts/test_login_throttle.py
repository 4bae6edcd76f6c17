"""Password guessing is throttled per login: LOGIN_FAILURE_LIMIT failures in LOGIN_FAILURE_WINDOW,
then 429 with Retry-After before any hash is computed; the failures survive the request's rollback."""

from __future__ import annotations

from typing import Any

import pytest
from sqlalchemy.orm import Session

from app.accounts import service
from app.accounts.exceptions import InvalidCredentials
from app.accounts.repository import LoginFailureRepository
from app.accounts.service import LOGIN_FAILURE_LIMIT, LOGIN_FAILURE_WINDOW
from app.core.errors import TooManyRequests
from app.models import utcnow
from tests.service_helpers import make_user


def _login(client: Any, login: str, password: str) -> Any:
    return client.post("/api/v1/tokens", json={"name": "t", "login": login, "password": password})


def test_the_api_refuses_a_login_after_the_limit_of_wrong_passwords(client: Any, db: Session) -> None:
    make_user(db, "bob")
    for _ in range(LOGIN_FAILURE_LIMIT):
        assert _login(client, "bob", "guess").status_code == 401
    refused = _login(client, "bob", "password-123")  # even the right password, now
    assert refused.status_code == 429, refused.text
    assert refused.json()["detail"] == "too many failed logins for 'bob': try again later"
    assert 0 < int(refused.headers["Retry-After"]) <= LOGIN_FAILURE_WINDOW.total_seconds()
    # Per login: another account, and an unknown name, are not affected by bob's failures.
    make_user(db, "carol")
    assert _login(client, "carol", "password-123").status_code == 201
    assert _login(client, "nobody", "x").status_code == 401


def test_the_limit_applies_to_unknown_logins_and_lifts_when_the_window_passes(db: Session) -> None:
    start = utcnow()
    for k in range(LOGIN_FAILURE_LIMIT):
        with pytest.raises(InvalidCredentials) as refused:
            service.authenticate(db, "Ghost", "x", now=start)
        db.add_all(refused.value.audit)  # what the request dependency persists after its rollback
        assert len(refused.value.audit) == 1, k
    db.flush()
    with pytest.raises(TooManyRequests) as throttled:
        service.authenticate(db, "ghost", "x", now=start)
    assert throttled.value.retry_after_s == LOGIN_FAILURE_WINDOW.total_seconds()
    later = start + LOGIN_FAILURE_WINDOW
    with pytest.raises(InvalidCredentials):
        service.authenticate(db, "ghost", "x", now=later)
    assert len(LoginFailureRepository(db).since("ghost", start - LOGIN_FAILURE_WINDOW)) == LOGIN_FAILURE_LIMIT
