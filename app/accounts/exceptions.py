"""Account errors (each carries its HTTP status)."""

from __future__ import annotations

from app.core.errors import Conflict, Forbidden, NotFound, Unauthorized, UnprocessableEntity


class UserExists(Conflict):
    code = "user_exists"


class InvalidUserData(UnprocessableEntity):
    code = "invalid_user"


class UserNotFound(NotFound):
    code = "user_not_found"


class NotAuthenticated(Unauthorized):
    code = "not_authenticated"


class InvalidCredentials(Unauthorized):
    code = "invalid_credentials"


class InvalidToken(Unauthorized):
    code = "invalid_token"


class TokenNotFound(NotFound):
    code = "token_not_found"


class AdminRequired(Forbidden):
    code = "admin_required"
