"""Sorting and paging a ranked board for display; number formatting of the tables."""

from __future__ import annotations

from typing import Any

import pytest

from app.pages.tables import BadTableQuery, arrange
from app.pages.web import fmt_number

COLUMNS = [
    {"key": "t_err_pct", "label": "t_err", "unit": "%", "higher_is_better": False},
    {"key": "coverage", "label": "coverage", "unit": "", "higher_is_better": True},
]


def _entry(rank: int, name: str, t_err: float | None, coverage: float | None, runtime_s: float | None) -> Any:
    return {
        "rank": rank,
        "method_name": name,
        "setting": "",
        "runtime_s": runtime_s,
        "created_at": None,
        "metrics": {"t_err_pct": t_err, "coverage": coverage},
    }


ENTRIES = [
    _entry(1, "a", 0.5, 0.9, 2.0),
    _entry(2, "B", 0.5, 1.0, None),
    _entry(3, "c", None, 0.9, 1.0),
    _entry(4, "d", 2.0, None, 3.0),
]


def _names(**kwargs: Any) -> list[str]:
    return [e["method_name"] for e in arrange(ENTRIES, COLUMNS, page=1, **kwargs).entries]


def test_default_is_the_services_rank_and_a_metric_sorts_better_first_missing_last() -> None:
    assert _names(sort=None, order=None) == ["a", "B", "c", "d"]
    assert _names(sort="t_err_pct", order=None) == ["a", "B", "d", "c"]  # lower is better; ties by rank
    assert _names(sort="coverage", order=None) == ["B", "a", "c", "d"]  # higher is better
    assert _names(sort="t_err_pct", order="desc") == ["d", "a", "B", "c"]  # missing stays last
    assert _names(sort="runtime", order=None) == ["c", "a", "d", "B"]
    assert _names(sort="method", order=None) == ["a", "B", "c", "d"]  # case-insensitive


def test_pages_cut_the_sorted_entries() -> None:
    first = arrange(ENTRIES, COLUMNS, sort="runtime", order=None, page=1, page_size=3)
    second = arrange(ENTRIES, COLUMNS, sort="runtime", order=None, page=2, page_size=3)
    assert (first.pages, first.total) == (2, 4)
    assert [e["method_name"] for e in first.entries + second.entries] == ["c", "a", "d", "B"]
    assert arrange([], COLUMNS, sort=None, order=None, page=1).pages == 1


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sort": "nope", "order": None, "page": 1}, "sort='nope' is not a column"),
        ({"sort": "rank", "order": "up", "page": 1}, "order='up'"),
        ({"sort": "rank", "order": None, "page": 0}, "page=0"),
    ],
)
def test_bad_queries_say_what_is_allowed(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(BadTableQuery, match=message):
        arrange(ENTRIES, COLUMNS, **kwargs)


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
