"""The schema's own guarantees, enforced by the database itself on both backends."""

from __future__ import annotations

import pytest
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.models import Base, User, utcnow


def _user(db: Session, name: str, email: str) -> User:
    user = User(name=name, email=email, password_hash="h", created_at=utcnow())
    db.add(user)
    db.flush()
    return user


def test_an_unknown_role_is_refused_by_its_check_constraint(db: Session) -> None:
    user = _user(db, "u", "u@x")
    db.commit()
    with pytest.raises(IntegrityError, match="ck_users_role"):
        db.execute(text("UPDATE users SET role = 'root' WHERE id = :id"), {"id": user.id})
    db.rollback()


def test_duplicate_user_names_are_refused(db: Session) -> None:
    _user(db, "same", "a@x")
    with pytest.raises(IntegrityError):
        _user(db, "same", "b@x")
    db.rollback()


def test_every_constraint_and_index_has_a_convention_name() -> None:
    for table in Base.metadata.tables.values():
        for constraint in table.constraints:
            assert constraint.name, f"{table.name}: unnamed {type(constraint).__name__}"
        for index in table.indexes:
            assert index.name and index.name.startswith("ix_"), f"{table.name}: index {index.name}"
