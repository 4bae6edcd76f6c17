"""CSV cells that a spreadsheet shows as text, never runs as a formula (OWASP "CSV injection").

A cell starting with `=`, `+`, `-`, `@`, a tab or a carriage return is read as a formula by Excel,
LibreOffice and Google Sheets (`=HYPERLINK(...)`, `+cmd|' /C calc'!A0`). Such a cell gets a leading
`'`, which spreadsheets treat as "text follows" and hide. Real numbers (`-0.25`, `1e-06`, `-inf`
written by the service itself) stay as they are, so numeric columns remain numeric.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any, Protocol

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
_NUMBER = re.compile(r"^[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?$|^[+-]?(?:inf|nan)$")


def neutralise_cell(value: object) -> object:
    """`value` unchanged unless it is text a spreadsheet would run as a formula; then `'` + text."""
    if value is None or isinstance(value, bool | int | float):
        return value
    text = str(value)
    if text.startswith(FORMULA_STARTS) and not _NUMBER.match(text):
        return "'" + text
    return text


def neutralise_row(values: Iterable[object]) -> list[object]:
    """Every cell of a CSV row through `neutralise_cell`."""
    return [neutralise_cell(v) for v in values]


class _Writer(Protocol):
    def writerow(self, row: Iterable[Any], /) -> Any: ...


class FormulaSafeWriter:
    """A `csv.writer` whose every row passes through `neutralise_row` first."""

    def __init__(self, writer: _Writer) -> None:
        self._writer = writer

    def writerow(self, row: Iterable[object]) -> Any:
        return self._writer.writerow(neutralise_row(row))

    def writerows(self, rows: Iterable[Iterable[object]]) -> None:
        for row in rows:
            self.writerow(row)
