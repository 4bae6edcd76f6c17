"""Submission errors; each carries its HTTP status and a stable code."""

from __future__ import annotations

from app.core.errors import (
    Conflict,
    NotFound,
    PayloadTooLarge,
    TooManyRequests,
    UnprocessableEntity,
)


class SubmissionNotFound(NotFound):
    code = "submission_not_found"


class InvalidSubmission(UnprocessableEntity):
    """Bad form fields (format, method name, metadata)."""

    code = "invalid_submission"


class InvalidArchive(UnprocessableEntity):
    """An unsafe or malformed archive, or one whose files do not match the track's sessions."""

    code = "invalid_archive"


class UploadTooLarge(PayloadTooLarge):
    code = "upload_too_large"


class QuotaExceeded(TooManyRequests):
    code = "quota_exceeded"


class InvalidTransition(Conflict):
    """The submission's status does not allow the operation (e.g. publishing before it is scored)."""

    code = "invalid_state"
