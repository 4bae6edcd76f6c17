"""Authentication dependencies: `Authorization: Bearer <token>`."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from app.accounts import service
from app.accounts.exceptions import NotAuthenticated
from app.core.deps import SAFE_METHODS, SessionDep
from app.models import ApiToken, User


def _bearer(request: Request) -> str | None:
    header = request.headers.get("authorization")
    if not header:
        return None
    scheme, _, value = header.partition(" ")
    if scheme.lower() != "bearer" or not value.strip():
        raise NotAuthenticated("Authorization header must be 'Bearer <token>'")
    return value.strip()


def get_optional_token(request: Request, db: SessionDep) -> ApiToken | None:
    """The request's valid bearer token, or None without an Authorization header."""
    token = _bearer(request)
    if token is None:
        return None
    # last_used_at is refreshed only by writing requests: they already hold the write lock.
    return service.authenticate_api_token(db, token, touch=request.method not in SAFE_METHODS)


def get_optional_user(token: Annotated[ApiToken | None, Depends(get_optional_token)]) -> User | None:
    return token.user if token is not None else None


def get_current_user(user: Annotated[User | None, Depends(get_optional_user)]) -> User:
    if user is None:
        raise NotAuthenticated("this needs an API token: send 'Authorization: Bearer <token>'")
    return user


def get_admin_user(user: Annotated[User, Depends(get_current_user)]) -> User:
    service.require_admin(user)
    return user


OptionalToken = Annotated[ApiToken | None, Depends(get_optional_token)]
OptionalUser = Annotated[User | None, Depends(get_optional_user)]
CurrentUser = Annotated[User, Depends(get_current_user)]
AdminUser = Annotated[User, Depends(get_admin_user)]
