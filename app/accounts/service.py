"""Account operations. Stateless functions over a session; they flush, never commit."""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy.orm import Session

from app.accounts.exceptions import (
    AdminRequired,
    InvalidCredentials,
    InvalidToken,
    InvalidUserData,
    TokenNotFound,
    UserExists,
    UserNotFound,
)
from app.accounts.repository import LoginFailureRepository, TokenRepository, UserRepository
from app.core import security
from app.core.errors import TooManyRequests
from app.models import ApiToken, User, utcnow

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{1,63}$")
EMAIL_RE = re.compile(r"^[^@\s]+@[^@\s]+$")
MIN_PASSWORD_CHARS = 8
LAST_USED_RESOLUTION = timedelta(minutes=5)
_DUMMY_HASH = security.hash_password("not a real password")


def create_user(db: Session, name: str, email: str, password: str, *, admin: bool = False) -> User:
    """A new user. Names: 2–64 of letters, digits, `_ . -`; passwords: at least 8 characters."""
    if not NAME_RE.match(name):
        raise InvalidUserData(f"user name {name!r}: use 2-64 letters, digits, '_', '.' or '-'")
    if not EMAIL_RE.match(email):
        raise InvalidUserData(f"e-mail {email!r} is not an address")
    if len(password) < MIN_PASSWORD_CHARS:
        raise InvalidUserData(f"password: at least {MIN_PASSWORD_CHARS} characters")
    users = UserRepository(db)
    existing = users.name_or_email_taken(name, email)
    if existing is not None:
        what = "name" if existing.name == name else "e-mail"
        raise UserExists(f"a user with this {what} already exists")
    user = User(
        name=name,
        email=email,
        password_hash=security.hash_password(password),
        role="admin" if admin else "user",
        created_at=utcnow(),
    )
    return users.add(user)


LOGIN_FAILURE_LIMIT = 10
"""Wrong passwords allowed for one login within `LOGIN_FAILURE_WINDOW`; then 429 until the oldest ages out."""

LOGIN_FAILURE_WINDOW = timedelta(minutes=15)


def authenticate(db: Session, login: str, password: str, *, now: datetime | None = None) -> User:
    """The active user with this name or e-mail and password; one message for every failure.

    Guessing is throttled per login (whether or not the account exists, so the limit reveals
    nothing): after `LOGIN_FAILURE_LIMIT` failures in `LOGIN_FAILURE_WINDOW`, further attempts are
    refused with 429 before any password hash is computed. Failures are recorded as audit rows,
    which outlive the request's rolled-back transaction.
    """
    now = now or utcnow()
    key = login.strip().lower()[:200]
    failures = LoginFailureRepository(db)
    recent = failures.since(key, now - LOGIN_FAILURE_WINDOW)
    if len(recent) >= LOGIN_FAILURE_LIMIT:
        oldest = recent[len(recent) - LOGIN_FAILURE_LIMIT]
        raise TooManyRequests(
            f"too many failed logins for {login!r}: try again later",
            retry_after_s=(oldest + LOGIN_FAILURE_WINDOW - now).total_seconds(),
        )
    user = UserRepository(db).by_login(login)
    if user is None:
        security.verify_password(_DUMMY_HASH, password)  # same cost as for a real account: no enumeration
    if user is None or not user.is_active or not security.verify_password(user.password_hash, password):
        refused = InvalidCredentials("wrong user name/e-mail or password")
        refused.audit.append(LoginFailureRepository.event(key, user, now))
        raise refused
    if security.password_needs_rehash(user.password_hash):
        user.password_hash = security.hash_password(password)
    return user


def active_user(db: Session, user_id: int) -> User | None:
    """The active user with this id, or None (a session cookie of a deleted or disabled account)."""
    user = UserRepository(db).get(user_id)
    return user if user is not None and user.is_active else None


def get_user_by_name(db: Session, name: str) -> User:
    user = UserRepository(db).by_name(name)
    if user is None:
        raise UserNotFound(f"no user {name!r}")
    return user


@dataclass(frozen=True)
class CreatedToken:
    token: ApiToken
    plaintext: str  # shown to the user once, never stored


def create_token(
    db: Session, user: User, name: str, *, lifetime_days: int | None, now: datetime | None = None
) -> CreatedToken:
    """A new API token for `user`, expiring after `lifetime_days` (None: never)."""
    name = name.strip()
    if not name or len(name) > 100:
        raise InvalidUserData("token name: 1-100 characters")
    now = now or utcnow()
    new = security.generate_token()
    token = ApiToken(
        user_id=user.id,
        name=name,
        prefix=new.prefix,
        token_hash=new.token_hash,
        created_at=now,
        expires_at=now + timedelta(days=lifetime_days) if lifetime_days is not None else None,
    )
    TokenRepository(db).add(token)
    return CreatedToken(token=token, plaintext=new.plaintext)


def authenticate_token(
    db: Session, plaintext: str, *, now: datetime | None = None, touch: bool = False
) -> User:
    """The owner of a valid (known, unrevoked, unexpired) token; `touch` refreshes `last_used_at`."""
    now = now or utcnow()
    if not security.looks_like_token(plaintext):
        raise InvalidToken("malformed API token (expected 'dbk_...')")
    token = TokenRepository(db).by_hash(security.hash_token(plaintext))
    if token is None:
        raise InvalidToken("unknown API token")
    if token.revoked_at is not None:
        raise InvalidToken(f"API token {token.prefix!r} was revoked")
    if token.expires_at is not None and token.expires_at <= now:
        raise InvalidToken(f"API token {token.prefix!r} expired on {token.expires_at:%Y-%m-%d %H:%M} UTC")
    user = token.user
    if not user.is_active:
        raise InvalidToken("the token's account is disabled")
    if touch and (token.last_used_at is None or now - token.last_used_at >= LAST_USED_RESOLUTION):
        token.last_used_at = now
    return user


def list_tokens(db: Session, user: User) -> list[ApiToken]:
    return list(TokenRepository(db).of_user(user.id))


def revoke_token(db: Session, user: User, token_id: int, *, now: datetime | None = None) -> ApiToken:
    token = TokenRepository(db).get_of_user(user.id, token_id)
    if token is None:
        raise TokenNotFound(f"you have no token {token_id}")
    if token.revoked_at is None:
        token.revoked_at = now or utcnow()
    return token


def require_admin(user: User) -> None:
    if not user.is_admin:
        raise AdminRequired("this needs an admin account")
