"""Password guessing is throttled per client address and per account, before any hash is computed;
refusals are a bounded summary (one row per key); a stranger cannot lock an account's login.

- one address: ADDRESS_FAILURE_LIMIT refusals in LOGIN_FAILURE_WINDOW, then 429 until the window ends;
- one account (name and e-mail together) or one unknown login: after ACCOUNT_FREE_FAILURES refusals,
  each attempt waits `account_delay` after the latest one, never longer than ACCOUNT_DELAY_CAP."""

from __future__ import annotations

import contextlib
from datetime import timedelta
from typing import Any

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.accounts import service
from app.accounts.exceptions import InvalidCredentials
from app.accounts.repository import LoginThrottleRepository
from app.accounts.service import (
    ACCOUNT_DELAY_CAP,
    ACCOUNT_FREE_FAILURES,
    ADDRESS_FAILURE_LIMIT,
    LOGIN_FAILURE_WINDOW,
    account_delay,
)
from app.core.errors import TooManyRequests
from app.models import LoginThrottle, RuleEvent, utcnow
from tests.service_helpers import make_user


def _login(client: Any, login: str, password: str) -> Any:
    return client.post("/api/v1/tokens", json={"name": "t", "login": login, "password": password})


def _refuse(db: Session, login: str, *, address: str | None, now: Any) -> None:
    """One refused login, with its counters written as the request dependency writes them."""
    with pytest.raises(InvalidCredentials) as refused:
        service.authenticate(db, login, "wrong-guess", address=address, now=now)
    for item in refused.value.audit:
        assert callable(item)
        item(db)
    db.flush()


def test_the_delay_grows_after_the_free_failures_and_is_capped() -> None:
    assert [account_delay(n).total_seconds() for n in range(ACCOUNT_FREE_FAILURES)] == [0.0] * 5
    assert [account_delay(ACCOUNT_FREE_FAILURES + k).total_seconds() for k in range(6)] == [
        1,
        2,
        4,
        8,
        16,
        30,
    ]
    assert account_delay(10_000) == ACCOUNT_DELAY_CAP


def test_name_and_email_share_one_account_counter(db: Session) -> None:
    user = make_user(db, "bob")
    now = utcnow()
    for k in range(ACCOUNT_FREE_FAILURES):
        _refuse(db, "bob" if k % 2 else "BOB@example.org", address=f"10.0.0.{k}", now=now)
    with pytest.raises(TooManyRequests) as throttled:
        service.authenticate(db, "bob@example.org", "password-123", address="10.9.9.9", now=now)
    assert throttled.value.retry_after_s == 1
    row = LoginThrottleRepository(db).current("account", str(user.id), now - LOGIN_FAILURE_WINDOW)
    assert row is not None and row.failures == ACCOUNT_FREE_FAILURES
    # After the delay the right password works, whichever of its logins is used.
    assert service.authenticate(db, "bob", "password-123", now=now + timedelta(seconds=1)).id == user.id


def test_a_stranger_is_stopped_by_address_first_and_the_owner_waits_at_most_the_cap(
    db: Session,
) -> None:
    user = make_user(db, "carol")
    start = utcnow()
    now = start
    refused = 0
    throttled_by_address = False
    while not throttled_by_address and refused < 10 * ADDRESS_FAILURE_LIMIT:
        try:
            _refuse(db, "carol", address="203.0.113.7", now=now)
            refused += 1
        except TooManyRequests as exc:
            if "this address" in exc.detail:
                throttled_by_address = True
            else:
                now += timedelta(seconds=exc.retry_after_s)  # the stranger waits as told, goes on
    assert throttled_by_address and refused == ADDRESS_FAILURE_LIMIT
    # The stranger's address is now refused before any hash, for the rest of the window...
    with pytest.raises(TooManyRequests, match="from this address"):
        service.authenticate(db, "someone-else", "x", address="203.0.113.7", now=now)
    # ...while the owner, from their own address, waits at most the cap after the last refusal.
    with pytest.raises(TooManyRequests) as owner_wait:
        service.authenticate(db, "carol", "password-123", address="198.51.100.1", now=now)
    assert owner_wait.value.retry_after_s <= ACCOUNT_DELAY_CAP.total_seconds()
    later = now + ACCOUNT_DELAY_CAP
    assert service.authenticate(db, "carol", "password-123", address="198.51.100.1", now=later).id == user.id


def test_refusals_are_a_bounded_summary_not_a_row_per_attempt(db: Session) -> None:
    now = utcnow()
    for k in range(3 * ACCOUNT_FREE_FAILURES):
        with contextlib.suppress(TooManyRequests):
            _refuse(db, f"random-name-{k % 3}", address="192.0.2.1", now=now + timedelta(minutes=k))
    counted = db.scalar(select(func.count()).select_from(LoginThrottle))
    assert counted == 4  # three unknown logins and one address
    assert db.scalar(select(func.count()).select_from(RuleEvent)) == 0
    # A new window restarts the counts, and stale rows are pruned.
    much_later = now + timedelta(days=1)
    _refuse(db, "another", address="192.0.2.2", now=much_later)
    rows = db.scalars(select(LoginThrottle).order_by(LoginThrottle.scope, LoginThrottle.key)).all()
    assert [(r.scope, r.key, r.failures) for r in rows] == [
        ("address", "192.0.2.2", 1),
        ("login", "another", 1),
    ]


def test_unknown_logins_are_throttled_like_accounts_so_the_throttle_reveals_nothing(db: Session) -> None:
    make_user(db, "dave")
    now = utcnow()
    for k in range(ACCOUNT_FREE_FAILURES):
        _refuse(db, "dave", address=f"10.1.0.{k}", now=now)
        _refuse(db, "ghost", address=f"10.2.0.{k}", now=now)
    waits = []
    for login in ("dave", "ghost"):
        with pytest.raises(TooManyRequests) as throttled:
            service.authenticate(db, login, "x", address="10.3.0.1", now=now)
        waits.append(throttled.value.retry_after_s)
    assert waits == [1, 1]


def test_the_api_throttles_per_address_and_per_account(client: Any, db: Session) -> None:
    make_user(db, "erin")
    for _ in range(ACCOUNT_FREE_FAILURES):
        assert _login(client, "erin", "guess").status_code == 401
    slowed = _login(client, "erin@example.org", "password-123")
    assert slowed.status_code == 429, slowed.text
    assert slowed.json()["detail"].startswith("too many failed logins for 'erin@example.org': try again in")
    assert 1 <= int(slowed.headers["Retry-After"]) <= ACCOUNT_DELAY_CAP.total_seconds()
    # Another account is not affected by erin's refusals.
    make_user(db, "frank")
    assert _login(client, "frank", "password-123").status_code == 201
    # The test client's address reaches its own limit with random names.
    statuses = [_login(client, f"nobody-{k}", "x").status_code for k in range(ADDRESS_FAILURE_LIMIT)]
    assert statuses.count(401) == ADDRESS_FAILURE_LIMIT - ACCOUNT_FREE_FAILURES
    refused = _login(client, "frank", "password-123")
    assert refused.status_code == 429 and "from this address" in refused.json()["detail"]
    db.rollback()
    assert db.scalar(select(func.count()).select_from(LoginThrottle)) == 2 + statuses.count(401)
