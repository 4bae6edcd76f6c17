"""Authentication dependencies: `Authorization: Bearer <token>`."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from app.accounts import service
from app.accounts.exceptions import NotAuthenticated
from app.core.deps import SAFE_METHODS, SessionDep
from app.models import User


def _bearer(request: Request) -> str | None:
    header = request.headers.get("authorization")
    if not header:
        return None
    scheme, _, value = header.partition(" ")
    if scheme.lower() != "bearer" or not value.strip():
        raise NotAuthenticated("Authorization header must be 'Bearer <token>'")
    return value.strip()


def get_optional_user(request: Request, db: SessionDep) -> User | None:
    token = _bearer(request)
    if token is None:
        return None
    # last_used_at is refreshed only by writing requests: they already hold the write lock.
    return service.authenticate_token(db, token, touch=request.method not in SAFE_METHODS)


def get_current_user(user: Annotated[User | None, Depends(get_optional_user)]) -> User:
    if user is None:
        raise NotAuthenticated("this needs an API token: send 'Authorization: Bearer <token>'")
    return user


def get_admin_user(user: Annotated[User, Depends(get_current_user)]) -> User:
    service.require_admin(user)
    return user


OptionalUser = Annotated[User | None, Depends(get_optional_user)]
CurrentUser = Annotated[User, Depends(get_current_user)]
AdminUser = Annotated[User, Depends(get_admin_user)]
