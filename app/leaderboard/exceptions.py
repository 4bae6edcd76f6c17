"""Errors of the leaderboard read path, each carrying its HTTP status (`app.core.errors`)."""

from __future__ import annotations

from app.core.errors import BadRequest


class BadBoardQuery(BadRequest):
    """A `sort` or `order` a board cannot be shown in; the message lists the allowed values."""

    code = "bad_query"
