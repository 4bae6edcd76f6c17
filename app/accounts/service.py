"""Account operations. Stateless functions over a session; they flush, never commit."""

from __future__ import annotations

import math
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
from app.accounts.repository import LoginThrottleRepository, TokenRepository, UserRepository
from app.core import security
from app.core.errors import TooManyRequests
from app.models import ApiToken, User, utcnow

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{1,63}$")
EMAIL_RE = re.compile(r"^[^@\s]+@[^@\s]+$")
CONTROL_RE = re.compile(r"[\x00-\x1f\x7f-\x9f]")
MIN_PASSWORD_CHARS = 8
LAST_USED_RESOLUTION = timedelta(minutes=5)
_DUMMY_HASH = security.hash_password("not a real password")


def create_user(db: Session, name: str, email: str, password: str, *, admin: bool = False) -> User:
    """A new user. Names: 2–64 of letters, digits, `_ . -`; passwords: at least 8 characters."""
    if not NAME_RE.match(name):
        raise InvalidUserData(f"user name {name!r}: use 2-64 letters, digits, '_', '.' or '-'")
    if not EMAIL_RE.match(email) or CONTROL_RE.search(email):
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


LOGIN_FAILURE_WINDOW = timedelta(minutes=15)
"""The window over which refused logins are counted (per address, per account, per unknown login)."""

ADDRESS_FAILURE_LIMIT = 30
"""Refused logins allowed from one client address within the window; then 429 until the window
ends, before any user lookup or password hash. This is what stops a stranger first: one address
can neither flood the hasher nor push an account's counter far."""

ACCOUNT_FREE_FAILURES = 5
"""Refused logins of one account (or unknown login) within the window before it slows down."""

ACCOUNT_DELAY_CAP = timedelta(seconds=30)
"""The longest wait an account's refusals impose: the account's counter only slows guessing
(1 s, 2 s, 4 s, ... after each further refusal), so its owner is never locked out for longer."""

ADDRESS, ACCOUNT, LOGIN = "address", "account", "login"


def account_delay(failures: int) -> timedelta:
    """How long after its latest refusal an account with `failures` refusals in the window waits."""
    if failures < ACCOUNT_FREE_FAILURES:
        return timedelta(0)
    exponent = min(failures - ACCOUNT_FREE_FAILURES, 16)
    return min(timedelta(seconds=2**exponent), ACCOUNT_DELAY_CAP)


def authenticate(
    db: Session, login: str, password: str, *, address: str | None = None, now: datetime | None = None
) -> User:
    """The active user with this name or e-mail and password; one message for every failure.

    Throttling, checked before any password hash is computed (429 with `Retry-After`):
    - per client `address`: `ADDRESS_FAILURE_LIMIT` refusals in `LOGIN_FAILURE_WINDOW`, then refused
      until the window ends;
    - per account (keyed by the user id, so its name and e-mail share one counter) or, for a login
      that matches no account, per normalised login (so the throttle reveals nothing): after
      `ACCOUNT_FREE_FAILURES` refusals each attempt waits `account_delay` after the latest one, at
      most `ACCOUNT_DELAY_CAP`.
    A refusal is counted in the bounded `LoginThrottle` summary (one row per key, pruned after the
    window), written after the request's rollback through the error's `audit` hook.
    """
    now = now or utcnow()
    window_start = now - LOGIN_FAILURE_WINDOW
    throttles = LoginThrottleRepository(db)
    if address:
        from_address = throttles.current(ADDRESS, address, window_start)
        if from_address is not None and from_address.failures >= ADDRESS_FAILURE_LIMIT:
            raise TooManyRequests(
                "too many failed logins from this address: try again later",
                retry_after_s=(from_address.window_started_at + LOGIN_FAILURE_WINDOW - now).total_seconds(),
            )
    user = UserRepository(db).by_login(login)
    scope, key = (ACCOUNT, str(user.id)) if user is not None else (LOGIN, login.strip().lower()[:200])
    counter = throttles.current(scope, key, window_start)
    if counter is not None:
        wait = counter.last_failure_at + account_delay(counter.failures) - now
        if wait > timedelta(0):
            raise TooManyRequests(
                f"too many failed logins for {login!r}: try again in {math.ceil(wait.total_seconds())} s",
                retry_after_s=wait.total_seconds(),
            )
    if user is None:
        security.verify_password(_DUMMY_HASH, password)  # same cost as for a real account: no enumeration
    if user is None or not user.is_active or not security.verify_password(user.password_hash, password):
        refused = InvalidCredentials("wrong user name/e-mail or password")
        keys = [(scope, key)] + ([(ADDRESS, address)] if address else [])

        def record(session: Session) -> None:
            repository = LoginThrottleRepository(session)
            for each_scope, each_key in keys:
                repository.record_failure(each_scope, each_key, now, window_start)

        refused.audit.append(record)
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
    db: Session,
    user: User,
    name: str,
    *,
    lifetime_days: int | None,
    parent: ApiToken | None = None,
    now: datetime | None = None,
) -> CreatedToken:
    """A new API token for `user`, expiring after `lifetime_days` (None: never). A token made with
    another token (`parent`) never outlives it: its expiry is the earlier of the two, and revoking
    the parent revokes it (`revoke_token`)."""
    name = name.strip()
    if not name or len(name) > 100:
        raise InvalidUserData("token name: 1-100 characters")
    now = now or utcnow()
    expires_at = now + timedelta(days=lifetime_days) if lifetime_days is not None else None
    if parent is not None and parent.expires_at is not None:
        expires_at = parent.expires_at if expires_at is None else min(expires_at, parent.expires_at)
    new = security.generate_token()
    token = ApiToken(
        user_id=user.id,
        name=name,
        prefix=new.prefix,
        token_hash=new.token_hash,
        created_at=now,
        expires_at=expires_at,
        parent_token_id=parent.id if parent is not None else None,
    )
    TokenRepository(db).add(token)
    return CreatedToken(token=token, plaintext=new.plaintext)


MAX_TOKEN_CHAIN = 64
"""Ancestors checked when a token is used (a chain is as long as tokens were made from tokens)."""


def authenticate_api_token(
    db: Session, plaintext: str, *, now: datetime | None = None, touch: bool = False
) -> ApiToken:
    """The valid (known, unrevoked, unexpired, active owner) token; `touch` refreshes `last_used_at`.
    A token whose parent (or any ancestor) was revoked or expired is refused too: this also covers
    a token made while its parent was being revoked."""
    now = now or utcnow()
    if not security.looks_like_token(plaintext):
        raise InvalidToken("malformed API token (expected 'dbk_...')")
    tokens = TokenRepository(db)
    token = tokens.by_hash(security.hash_token(plaintext))
    if token is None:
        raise InvalidToken("unknown API token")
    ancestor: ApiToken | None = token
    for _ in range(MAX_TOKEN_CHAIN):
        if ancestor is None:
            break
        if ancestor.revoked_at is not None:
            what = (
                "was revoked"
                if ancestor is token
                else f"was made by token {ancestor.prefix!r}, which was revoked"
            )
            raise InvalidToken(f"API token {token.prefix!r} {what}")
        if ancestor.expires_at is not None and ancestor.expires_at <= now:
            raise InvalidToken(
                f"API token {token.prefix!r} expired on {ancestor.expires_at:%Y-%m-%d %H:%M} UTC"
            )
        ancestor = tokens.get(ancestor.parent_token_id) if ancestor.parent_token_id is not None else None
    if not token.user.is_active:
        raise InvalidToken("the token's account is disabled")
    if touch and (token.last_used_at is None or now - token.last_used_at >= LAST_USED_RESOLUTION):
        token.last_used_at = now
    return token


def authenticate_token(
    db: Session, plaintext: str, *, now: datetime | None = None, touch: bool = False
) -> User:
    """The owner of a valid token (`authenticate_api_token`)."""
    return authenticate_api_token(db, plaintext, now=now, touch=touch).user


def list_tokens(db: Session, user: User) -> list[ApiToken]:
    return list(TokenRepository(db).of_user(user.id))


def revoke_token(db: Session, user: User, token_id: int, *, now: datetime | None = None) -> ApiToken:
    """Revoke one of `user`'s tokens and every token made from it, transitively."""
    tokens = TokenRepository(db)
    token = tokens.get_of_user(user.id, token_id)
    if token is None:
        raise TokenNotFound(f"you have no token {token_id}")
    now = now or utcnow()
    frontier = [token]
    for _ in range(MAX_TOKEN_CHAIN):
        if not frontier:
            break
        for each in frontier:
            if each.revoked_at is None:
                each.revoked_at = now
        frontier = list(tokens.children([each.id for each in frontier]))
    return token


def require_admin(user: User) -> None:
    if not user.is_admin:
        raise AdminRequired("this needs an admin account")
