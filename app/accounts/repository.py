"""Queries on users and API tokens."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import func, or_, select
from sqlalchemy.orm import Session

from app.models import ApiToken, RuleEvent, RuleEventKind, User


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


class LoginFailureRepository:
    """Failed password logins, kept in the rule-event ledger (kind `login_failed`, detail = login)."""

    KIND = RuleEventKind.LOGIN_FAILED

    def __init__(self, db: Session) -> None:
        self.db = db

    def since(self, login_key: str, since: datetime) -> Sequence[datetime]:
        """Times of the failures for `login_key` after `since`, oldest first."""
        return self.db.scalars(
            select(RuleEvent.created_at)
            .where(RuleEvent.kind == self.KIND, RuleEvent.detail == login_key, RuleEvent.created_at > since)
            .order_by(RuleEvent.created_at)
        ).all()

    @classmethod
    def event(cls, login_key: str, user: User | None, now: datetime) -> RuleEvent:
        return RuleEvent(user_id=user.id if user else None, kind=cls.KIND, detail=login_key, created_at=now)


class TokenRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def by_hash(self, token_hash: str) -> ApiToken | None:
        return self.db.scalars(select(ApiToken).where(ApiToken.token_hash == token_hash)).first()

    def of_user(self, user_id: int) -> Sequence[ApiToken]:
        return self.db.scalars(
            select(ApiToken).where(ApiToken.user_id == user_id).order_by(ApiToken.id)
        ).all()

    def get_of_user(self, user_id: int, token_id: int) -> ApiToken | None:
        return self.db.scalars(
            select(ApiToken).where(ApiToken.user_id == user_id, ApiToken.id == token_id)
        ).first()

    def add(self, token: ApiToken) -> ApiToken:
        self.db.add(token)
        self.db.flush()
        return token
