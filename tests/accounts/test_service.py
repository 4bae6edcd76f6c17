"""Accounts: validated creation, login by name or e-mail, tokens that expire and can be revoked."""

from __future__ import annotations

from datetime import timedelta

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.accounts import service
from app.accounts.exceptions import InvalidCredentials, InvalidToken, InvalidUserData, UserExists
from app.models import ApiToken, utcnow


def test_users_are_validated_and_unique_by_name_and_case_insensitive_email(db: Session) -> None:
    user = service.create_user(db, "alice", "Alice@Example.org", "password-123")
    assert (user.role, user.is_admin) == ("user", False)
    assert user.password_hash.startswith("$argon2id$") and "password-123" not in user.password_hash
    with pytest.raises(UserExists, match="name"):
        service.create_user(db, "alice", "other@example.org", "password-123")
    with pytest.raises(UserExists, match="e-mail"):
        service.create_user(db, "alice2", "alice@example.org", "password-123")
    with pytest.raises(InvalidUserData, match="at least 8"):
        service.create_user(db, "bob", "bob@example.org", "short")
    with pytest.raises(InvalidUserData, match="not an address"):
        service.create_user(db, "bob", "bob-at-example", "password-123")
    assert service.create_user(db, "root", "root@example.org", "password-123", admin=True).is_admin


def test_login_by_name_or_email_with_one_message_for_every_failure(db: Session) -> None:
    service.create_user(db, "alice", "alice@example.org", "password-123")
    assert service.authenticate(db, "alice", "password-123").name == "alice"
    assert service.authenticate(db, "ALICE@example.org", "password-123").name == "alice"
    for login, password in (("alice", "wrong-password"), ("nobody", "password-123")):
        with pytest.raises(InvalidCredentials) as info:
            service.authenticate(db, login, password)
        assert str(info.value) == "wrong user name/e-mail or password"


def test_tokens_are_stored_hashed_and_refused_when_revoked_or_expired(db: Session) -> None:
    user = service.create_user(db, "alice", "alice@example.org", "password-123")
    now = utcnow()
    created = service.create_token(db, user, "ci", lifetime_days=10, now=now)
    stored = db.scalars(select(ApiToken)).one()
    assert created.plaintext not in (stored.token_hash, stored.prefix, stored.name)
    assert stored.expires_at == now + timedelta(days=10)
    assert service.authenticate_token(db, created.plaintext, now=now + timedelta(days=9)).id == user.id
    with pytest.raises(InvalidToken, match="expired on"):
        service.authenticate_token(db, created.plaintext, now=now + timedelta(days=10))
    service.revoke_token(db, user, stored.id, now=now)
    with pytest.raises(InvalidToken, match="was revoked"):
        service.authenticate_token(db, created.plaintext, now=now)
    with pytest.raises(InvalidToken, match="malformed"):
        service.authenticate_token(db, "not-a-token")


def test_last_used_is_refreshed_at_most_every_five_minutes(db: Session) -> None:
    user = service.create_user(db, "alice", "alice@example.org", "password-123")
    now = utcnow()
    created = service.create_token(db, user, "ci", lifetime_days=None, now=now)
    service.authenticate_token(db, created.plaintext, now=now, touch=True)
    assert created.token.last_used_at == now
    service.authenticate_token(db, created.plaintext, now=now + timedelta(minutes=4), touch=True)
    assert created.token.last_used_at == now
    service.authenticate_token(db, created.plaintext, now=now + timedelta(minutes=6), touch=True)
    assert created.token.last_used_at == now + timedelta(minutes=6)
    assert created.token.expires_at is None
