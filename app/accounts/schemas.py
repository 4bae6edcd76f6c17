"""API schemas of accounts (never the password hash, never a stored token hash)."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from app.core.text import Name, Text


class UserRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    role: str
    created_at: datetime


class TokenCreate(BaseModel):
    """Create a token. Authenticate with a bearer token, or give `login` + `password` here."""

    name: Name = Field(min_length=1, max_length=100)
    lifetime_days: int | None = Field(default=None, ge=1, le=3650, description="default: server setting")
    login: Name | None = Field(default=None, description="user name or e-mail (when not using a token)")
    password: Text | None = Field(default=None, max_length=1024)


class TokenRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    prefix: str
    created_at: datetime
    expires_at: datetime | None
    revoked_at: datetime | None
    last_used_at: datetime | None


class TokenCreated(TokenRead):
    token: str = Field(description="the token itself: shown only now, store it safely")
