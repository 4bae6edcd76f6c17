"""Errors a person can act on.

`UserError` is the root of every expected failure outside the scorer (bad arguments, a broken
benchmark folder, a missing file). The CLI prints it as one `error:` line and exits with
`EXIT_BAD_INPUT`; the API renders subclasses that carry an HTTP status as 4xx JSON.
"""

from __future__ import annotations

EXIT_BAD_INPUT = 2


class UserError(Exception):
    """An expected failure caused by input; the message names the file, line or field."""
