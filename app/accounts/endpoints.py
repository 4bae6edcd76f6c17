"""/api/v1/me and /api/v1/tokens."""

from __future__ import annotations

from fastapi import APIRouter, status

from app.accounts import service
from app.accounts.dependencies import CurrentUser, OptionalUser
from app.accounts.exceptions import NotAuthenticated
from app.accounts.schemas import TokenCreate, TokenCreated, TokenRead, UserRead
from app.core.deps import EntityId, SessionDep, SettingsDep

router = APIRouter(tags=["accounts"])


@router.get("/me", response_model=UserRead)
def read_me(user: CurrentUser) -> UserRead:
    return UserRead.model_validate(user)


@router.post("/tokens", response_model=TokenCreated, status_code=status.HTTP_201_CREATED)
def create_token(
    body: TokenCreate, db: SessionDep, settings: SettingsDep, user: OptionalUser
) -> TokenCreated:
    """A new API token (the response is the only time it is shown)."""
    if user is None:
        if body.login is None or body.password is None:
            raise NotAuthenticated("send 'Authorization: Bearer <token>' or give login and password")
        user = service.authenticate(db, body.login, body.password)
    lifetime = body.lifetime_days or settings.token_lifetime_days
    created = service.create_token(db, user, body.name, lifetime_days=lifetime)
    return TokenCreated(**TokenRead.model_validate(created.token).model_dump(), token=created.plaintext)


@router.get("/tokens", response_model=list[TokenRead])
def list_tokens(db: SessionDep, user: CurrentUser) -> list[TokenRead]:
    return [TokenRead.model_validate(t) for t in service.list_tokens(db, user)]


@router.delete("/tokens/{token_id}", response_model=TokenRead)
def revoke_token(token_id: EntityId, db: SessionDep, user: CurrentUser) -> TokenRead:
    return TokenRead.model_validate(service.revoke_token(db, user, token_id))
