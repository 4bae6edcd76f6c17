"""Sorting and paging a ranked board for display (pure functions over the service's result).

The service ranks (DESIGN §5); a page may show the same entries ordered by another column. Ranks
stay the service's, so "sorted by runtime" still shows where each entry stands. Entries without a
value sort last in either order.

This works on the whole board the service returns. Once the service pages the board itself
(`limit`/`offset`), sorting by another column belongs in its query: then the page handler passes
`sort`/`order`/`page` through and shows the result as it comes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from app.core.errors import BadRequest

PAGE_SIZE = 50
FIXED_SORTS = {
    "rank": "rank",
    "method": "method_name",
    "setting": "setting",
    "runtime": "runtime_s",
    "date": "created_at",
}
"""Sortable columns besides the track's metrics: URL name -> entry field."""


class BadTableQuery(BadRequest):
    code = "bad_query"


@dataclass(frozen=True)
class TableView:
    entries: list[Mapping[str, Any]]
    sort: str
    order: str  # "asc" | "desc"
    page: int
    pages: int
    total: int


def default_order(sort: str, columns: Sequence[Mapping[str, Any]]) -> str:
    """Better first for a metric; ascending (rank, name, oldest) otherwise; runtime fastest first."""
    for column in columns:
        if column["key"] == sort:
            return "desc" if column["higher_is_better"] else "asc"
    return "desc" if sort == "date" else "asc"


def arrange(
    entries: Sequence[Mapping[str, Any]],
    columns: Sequence[Mapping[str, Any]],
    *,
    sort: str | None,
    order: str | None,
    page: int,
    page_size: int = PAGE_SIZE,
) -> TableView:
    """`entries` sorted by `sort` (a metric key or a `FIXED_SORTS` name) in `order`, cut to `page`."""
    metric_keys = [c["key"] for c in columns]
    sort = sort or "rank"
    if sort not in FIXED_SORTS and sort not in metric_keys:
        known = ", ".join([*FIXED_SORTS, *metric_keys])
        raise BadTableQuery(f"sort={sort!r} is not a column (columns: {known})")
    order = order or default_order(sort, columns)
    if order not in ("asc", "desc"):
        raise BadTableQuery(f"order={order!r}: use 'asc' or 'desc'")
    if page < 1:
        raise BadTableQuery(f"page={page}: pages start at 1")

    def value(entry: Mapping[str, Any]) -> Any:
        if sort in FIXED_SORTS:
            raw = entry.get(FIXED_SORTS[sort])
            return raw.lower() if isinstance(raw, str) else raw
        return entry["metrics"].get(sort)

    present = [e for e in entries if value(e) not in (None, "")]
    missing = [e for e in entries if value(e) in (None, "")]
    # Python's sort is stable, also with reverse=True: equal values keep the service's rank order.
    present.sort(key=lambda e: e["rank"])
    present.sort(key=value, reverse=order == "desc")
    ordered = present + missing
    pages = max(1, -(-len(ordered) // page_size))
    start = (page - 1) * page_size
    return TableView(
        entries=ordered[start : start + page_size],
        sort=sort,
        order=order,
        page=page,
        pages=pages,
        total=len(ordered),
    )
