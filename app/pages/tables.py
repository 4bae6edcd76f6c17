"""A board page as the HTML table shows it: the service's page of entries (sorted and cut by the
database, `app.leaderboard.service`) with the pager's numbers.

Ranks stay the service's, so "sorted by runtime" still shows where each entry stands."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

PAGE_SIZE = 50


@dataclass(frozen=True)
class TableView:
    entries: list[Mapping[str, Any]]
    sort: str
    order: str  # "asc" | "desc"
    page: int
    pages: int
    total: int


def page_offset(page: int, page_size: int = PAGE_SIZE) -> int:
    """The offset of page `page` (1-based) of `page_size` entries."""
    return (page - 1) * page_size


def table_view(board: Mapping[str, Any], page: int, page_size: int = PAGE_SIZE) -> TableView:
    """The table of one page of `board` (a `leaderboard` / `session_leaderboard` result read with
    `limit=page_size, offset=page_offset(page)`)."""
    total = int(board["total"])
    return TableView(
        entries=list(board["entries"]),
        sort=board["sort"],
        order=board["order"],
        page=page,
        pages=max(1, -(-total // page_size)),
        total=total,
    )
