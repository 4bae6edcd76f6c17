"""Queries on users and API tokens."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import case, delete, func, or_, select
from sqlalchemy.dialects.postgresql import insert as postgresql_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.orm import Session

from app.models import ApiToken, LoginThrottle, User


class UserRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def get(self, user_id: int) -> User | None:
        return self.db.get(User, user_id)

    def by_name(self, name: str) -> User | None:
        return self.db.scalars(select(User).where(User.name == name)).first()

    def by_login(self, login: str) -> User | None:
        """The user whose name or (case-insensitive) e-mail is `login`."""
        return self.db.scalars(
            select(User).where(or_(User.name == login, func.lower(User.email) == login.lower()))
        ).first()

    def name_or_email_taken(self, name: str, email: str) -> User | None:
        return self.db.scalars(
            select(User).where(or_(User.name == name, func.lower(User.email) == email.lower()))
        ).first()

    def add(self, user: User) -> User:
        self.db.add(user)
        self.db.flush()
        return user


class LoginThrottleRepository:
    """The bounded summary of refused logins (`LoginThrottle`: one row per scope and key)."""

    def __init__(self, db: Session) -> None:
        self.db = db

    def current(self, scope: str, key: str, window_start: datetime) -> LoginThrottle | None:
        """The row of `key` if its window started after `window_start` (an older one counts nothing)."""
        # populate_existing: the counters change by Core upserts, behind the identity map's back.
        return self.db.scalars(
            select(LoginThrottle)
            .where(
                LoginThrottle.scope == scope,
                LoginThrottle.key == key,
                LoginThrottle.window_started_at > window_start,
            )
            .execution_options(populate_existing=True)
        ).first()

    def record_failure(self, scope: str, key: str, now: datetime, window_start: datetime) -> None:
        """Count one refused login for `key` in a single atomic upsert (concurrent refusals on
        PostgreSQL add up); a window that started before `window_start` restarts at 1. Rows whose
        last failure is older than the window are pruned, so the table stays bounded."""
        dialect = self.db.get_bind().dialect.name
        insert = postgresql_insert if dialect == "postgresql" else sqlite_insert
        in_window = LoginThrottle.window_started_at > window_start
        statement = insert(LoginThrottle).values(
            scope=scope, key=key, window_started_at=now, failures=1, last_failure_at=now
        )
        statement = statement.on_conflict_do_update(
            index_elements=[LoginThrottle.scope, LoginThrottle.key],
            set_={
                "failures": case((in_window, LoginThrottle.failures + 1), else_=1),
                "window_started_at": case((in_window, LoginThrottle.window_started_at), else_=now),
                "last_failure_at": now,
            },
        )
        self.db.execute(statement)
        self.db.execute(delete(LoginThrottle).where(LoginThrottle.last_failure_at <= window_start))

    def count(self) -> int:
        return int(self.db.scalar(select(func.count()).select_from(LoginThrottle)) or 0)


class TokenRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def by_hash(self, token_hash: str) -> ApiToken | None:
        return self.db.scalars(select(ApiToken).where(ApiToken.token_hash == token_hash)).first()

    def of_user(self, user_id: int) -> Sequence[ApiToken]:
        return self.db.scalars(
            select(ApiToken).where(ApiToken.user_id == user_id).order_by(ApiToken.id)
        ).all()

    def get(self, token_id: int) -> ApiToken | None:
        return self.db.get(ApiToken, token_id)

    def children(self, token_ids: Sequence[int]) -> Sequence[ApiToken]:
        return self.db.scalars(select(ApiToken).where(ApiToken.parent_token_id.in_(token_ids))).all()

    def get_of_user(self, user_id: int, token_id: int) -> ApiToken | None:
        return self.db.scalars(
            select(ApiToken).where(ApiToken.user_id == user_id, ApiToken.id == token_id)
        ).first()

    def add(self, token: ApiToken) -> ApiToken:
        self.db.add(token)
        self.db.flush()
        return token
