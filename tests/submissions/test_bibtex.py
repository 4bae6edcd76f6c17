"""The strict BibTeX checker: one entry, balanced braces, unique fields; refusals name problem and line."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.submissions.bibtex import MAX_BIBTEX_CHARS, check_bibtex, generated_bibtex


@pytest.mark.parametrize(
    "entry",
    [
        "@article{smith2024,\n  title = {A {Nested} Title},\n  year = 2024,\n}",
        '@InProceedings{k:1, author = "Doe, J. and {Roe}", title = {T}}',
        "@misc(k, title = {x} # { y })",
        "  @book{b, title={x}}  \n",
    ],
)
def test_valid_entries_come_back_stripped(entry: str) -> None:
    assert check_bibtex(entry) == entry.strip()


def test_empty_means_no_entry() -> None:
    assert check_bibtex(" \n ") == ""


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("title = {x}", "BibTeX line 1: an entry starts with @type{"),
        ("@string{a = {b}}", "BibTeX line 1: @string is not a citation entry"),
        ("@article{, title = {x}}", "BibTeX line 1: the entry has no citation key"),
        ("@article{k,\n title = {open}\n", "BibTeX line 2: expected ',' or the closing '}' of the entry"),
        ("@article{k,\n title = {open", "BibTeX line 2: a '{' is never closed"),
        ('@article{k, title = "open}', "BibTeX line 1: a '}' inside a quoted value closes nothing"),
        ('@article{k, title = "open', 'BibTeX line 1: a quoted value (") is never closed'),
        ("@article{k, title = {a}, Title = {b}}", "BibTeX line 1: field 'title' is given twice"),
        ("@article{k, title {a}}", "BibTeX line 1: field 'title' has no '=' after its name"),
        ("@article{k, title = }", "BibTeX line 1: field 'title' has no value"),
        ("@article{k}", "BibTeX line 1: the entry has no fields"),
        ("@article{k, title = {a}}\n@misc{j, title = {b}}", "BibTeX line 2: text after the end of the entry"),
        ("@article{k, title = {a\x07}}", "BibTeX line 1: control character U+0007 is not allowed"),
        ("@article{k,\n title = {\x00}}", "BibTeX line 2: control character U+0000 is not allowed"),
    ],
)
def test_refusals_name_the_problem_and_its_line(entry: str, message: str) -> None:
    with pytest.raises(ValueError) as refused:
        check_bibtex(entry)
    assert str(refused.value).startswith(message), str(refused.value)


def test_the_size_is_capped() -> None:
    entry = "@misc{k, note = {" + "x" * MAX_BIBTEX_CHARS + "}}"
    with pytest.raises(ValueError, match=f"at most {MAX_BIBTEX_CHARS} are allowed"):
        check_bibtex(entry)


def test_a_generated_entry_passes_the_checker_whatever_the_names() -> None:
    entry = generated_bibtex(
        method_id=7, name="Odd {name \\ with} braces", authors=["a", "b"], year=2026, url="", note="n"
    )
    assert entry == (
        "@misc{drivebench7,\n  title = {Odd (name / with) braces},\n  author = {a and b},\n"
        "  year = {2026},\n  note = {n}\n}"
    )
    assert check_bibtex(entry) == entry


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=st.sampled_from('@{}()",=# \n\tabkK0_-.:x'), max_size=80))
def test_any_text_is_an_entry_or_a_value_error_never_a_crash(text: str) -> None:
    try:
        checked = check_bibtex(text)
    except ValueError as exc:
        assert str(exc).startswith("BibTeX line ")
    else:
        assert checked == text.strip()
        assert checked == "" or check_bibtex(checked) == checked
