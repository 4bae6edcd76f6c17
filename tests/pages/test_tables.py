"""Paging a board for display (its sorting is the service's: tests/leaderboard/test_board_sort.py);
number formatting of the tables."""

from __future__ import annotations

import pytest

from app.pages.tables import page_offset, table_view
from app.pages.web import fmt_number


def test_the_table_shows_the_services_page_and_counts_the_pages() -> None:
    board = {"total": 101, "sort": "runtime", "order": "desc", "entries": [{"rank": 7}, {"rank": 3}]}
    view = table_view(board, 3, page_size=50)
    assert (view.pages, view.total, view.page, view.sort, view.order) == (3, 101, 3, "runtime", "desc")
    assert [e["rank"] for e in view.entries] == [7, 3]  # as the service ordered them
    assert table_view({**board, "total": 0, "entries": []}, 1).pages == 1
    assert table_view({**board, "total": 100}, 1, page_size=50).pages == 2
    assert (page_offset(1), page_offset(3, page_size=50)) == (0, 100)


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (3, "3"),
        (0.0, "0"),
        (0.15251, "0.1525"),
        (2.28734, "2.287"),
        (39.8, "39.8"),
        (1.4e-16, "1.400e-16"),
        (2.5e6, "2.500e+06"),
        (float("nan"), "NaN"),
        (-0.0381, "-0.0381"),
        (0.001234, "0.001234"),
        (12345.67, "12345.7"),
        (100.0, "100"),
    ],
)
def test_numbers_keep_four_significant_digits(value: float, text: str) -> None:
    assert fmt_number(value) == text
