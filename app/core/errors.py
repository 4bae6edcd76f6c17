"""Errors a person can act on.

`UserError` is the root of every expected failure outside the scorer (bad arguments, a broken
benchmark folder, a missing file). The CLI prints it as one `error:` line and exits with
`EXIT_BAD_INPUT`; the API renders subclasses that carry an HTTP status as 4xx JSON.

`HTTPError` subclasses carry their HTTP status and a stable machine-readable `code`; one handler in
`app.main` renders every one of them as `{"error": code, "detail": message}` plus their headers.
Domain packages subclass these in their `exceptions.py` (e.g. `SubmissionNotFound(NotFound)`).
"""

from __future__ import annotations

EXIT_BAD_INPUT = 2
EXIT_TRY_AGAIN = 75  # sysexits.h EX_TEMPFAIL: the database was busy or unreachable


class UserError(Exception):
    """An expected failure caused by input; the message names the file, line or field."""


class HTTPError(UserError):
    """A `UserError` with an HTTP status, an error code and optional response headers."""

    status_code: int = 400
    code: str = "bad_request"

    def __init__(
        self, detail: str, *, headers: dict[str, str] | None = None, code: str | None = None
    ) -> None:
        super().__init__(detail)
        self.detail = detail
        self.headers = dict(headers or {})
        if code is not None:
            self.code = code
        # Audit rows (ORM objects, or callables taking the session) to persist although the
        # request's transaction is rolled back, e.g. the rule event of a refused upload or a refused
        # login's counter; the request session dependency stores them.
        self.audit: list[object] = []


class BadRequest(HTTPError):
    status_code = 400
    code = "bad_request"


class Unauthorized(HTTPError):
    status_code = 401
    code = "unauthorized"

    def __init__(
        self, detail: str, *, headers: dict[str, str] | None = None, code: str | None = None
    ) -> None:
        super().__init__(detail, headers={"WWW-Authenticate": "Bearer", **(headers or {})}, code=code)


class Forbidden(HTTPError):
    status_code = 403
    code = "forbidden"


class NotFound(HTTPError):
    status_code = 404
    code = "not_found"


class Conflict(HTTPError):
    status_code = 409
    code = "conflict"


class PayloadTooLarge(HTTPError):
    status_code = 413
    code = "payload_too_large"


class UnprocessableEntity(HTTPError):
    status_code = 422
    code = "invalid_input"


class TooManyRequests(HTTPError):
    """A quota or rate limit; `retry_after_s` becomes the `Retry-After` header (whole seconds, rounded up)."""

    status_code = 429
    code = "quota_exceeded"

    def __init__(self, detail: str, *, retry_after_s: float, headers: dict[str, str] | None = None) -> None:
        import math

        self.retry_after_s = max(1, math.ceil(retry_after_s))
        super().__init__(detail, headers={"Retry-After": str(self.retry_after_s), **(headers or {})})


class ServiceUnavailable(HTTPError):
    status_code = 503
    code = "unavailable"
