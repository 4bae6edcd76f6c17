"""Submission errors; each carries its HTTP status and a stable code."""

from __future__ import annotations

from app.core.errors import (
    Conflict,
    Forbidden,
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


class ArchiveTooLarge(InvalidArchive):
    """An archive or member that expands beyond a size cap (413; the message names the limit)."""

    status_code = 413
    code = "archive_too_large"


class UploadTooLarge(PayloadTooLarge):
    code = "upload_too_large"


class QuotaExceeded(TooManyRequests):
    code = "quota_exceeded"


class InvalidTransition(Conflict):
    """The submission's status does not allow the operation (e.g. publishing before it is scored)."""

    code = "invalid_state"


class NotOwner(Forbidden):
    """An action only the submission's owner may take (publishing), attempted by an admin."""

    code = "not_owner"
