"""/api/v1/me and /api/v1/tokens."""

from __future__ import annotations

from fastapi import APIRouter, Request, status

from app.accounts import service
from app.accounts.dependencies import CurrentUser, OptionalToken
from app.accounts.exceptions import NotAuthenticated
from app.accounts.schemas import TokenCreate, TokenCreated, TokenRead, UserRead
from app.core.deps import EntityId, SessionDep, SettingsDep

router = APIRouter(tags=["accounts"])


@router.get("/me", response_model=UserRead)
def read_me(user: CurrentUser) -> UserRead:
    return UserRead.model_validate(user)


@router.post("/tokens", response_model=TokenCreated, status_code=status.HTTP_201_CREATED)
def create_token(
    request: Request, body: TokenCreate, db: SessionDep, settings: SettingsDep, parent: OptionalToken
) -> TokenCreated:
    """A new API token (the response is the only time it is shown). One made with a bearer token
    expires no later than that token and is revoked with it."""
    if parent is None:
        if body.login is None or body.password is None:
            raise NotAuthenticated("send 'Authorization: Bearer <token>' or give login and password")
        address = request.client.host if request.client is not None else None
        user = service.authenticate(db, body.login, body.password, address=address)
    else:
        user = parent.user
    lifetime = body.lifetime_days or settings.token_lifetime_days
    created = service.create_token(db, user, body.name, lifetime_days=lifetime, parent=parent)
    return TokenCreated(**TokenRead.model_validate(created.token).model_dump(), token=created.plaintext)


@router.get("/tokens", response_model=list[TokenRead])
def list_tokens(db: SessionDep, user: CurrentUser) -> list[TokenRead]:
    return [TokenRead.model_validate(t) for t in service.list_tokens(db, user)]


@router.delete("/tokens/{token_id}", response_model=TokenRead)
def revoke_token(token_id: EntityId, db: SessionDep, user: CurrentUser) -> TokenRead:
    return TokenRead.model_validate(service.revoke_token(db, user, token_id))
