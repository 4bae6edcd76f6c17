"""CSV cells a spreadsheet would run as formulas get a leading quote; real numbers stay numbers."""

from __future__ import annotations

import csv
import io

import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.core.csv_cells import FORMULA_STARTS, FormulaSafeWriter, neutralise_cell


@pytest.mark.parametrize(
    ("cell", "expected"),
    [
        (
            '=HYPERLINK("http://evil.example/?x="&A1,"click")',
            '\'=HYPERLINK("http://evil.example/?x="&A1,"click")',
        ),
        ("+cmd|' /C calc'!A0", "'+cmd|' /C calc'!A0"),
        ("-2+3", "'-2+3"),
        ("@SUM(A1)", "'@SUM(A1)"),
        ("\tx", "'\tx"),
        ("\rx", "'\rx"),
        ("-0.25", "-0.25"),
        ("+1e-06", "+1e-06"),
        ("-inf", "-inf"),
        ("plain", "plain"),
        ("", ""),
        (-1.5, -1.5),
        (3, 3),
        (True, True),
        (None, None),
    ],
)
def test_formula_cells_are_quoted_and_numbers_are_not(cell: object, expected: object) -> None:
    assert neutralise_cell(cell) == expected


@given(st.text())
def test_no_text_cell_ever_starts_a_formula_unless_it_is_a_number(text: str) -> None:
    out = neutralise_cell(text)
    assert isinstance(out, str)
    if out.startswith(FORMULA_STARTS):
        float(out)  # only a real number may start like a formula
    assert out in (text, "'" + text)


@given(st.floats(allow_nan=False) | st.integers())
def test_numbers_written_as_text_stay_unchanged(number: float) -> None:
    assert neutralise_cell(repr(number)) == repr(number)


def test_the_writer_wraps_every_cell() -> None:
    out = io.StringIO()
    FormulaSafeWriter(csv.writer(out, lineterminator="\n")).writerow(["=1+1", -2.0, "ok"])
    assert out.getvalue() == "'=1+1,-2.0,ok\n"
