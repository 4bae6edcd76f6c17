"""A method's citation: one strict BibTeX entry, checked when its owner saves it, and the @misc
entry the pages show when the owner gave none.

The checker accepts exactly one `@type{key, field = value, ...}` entry: `type` letters only (not
`@string`, `@preamble` or `@comment`), a key of letters, digits and `_:-./+`, field names unique,
each value a `{...}` group (braces balanced), a `"..."` string (braces balanced inside) or a bare
number or word, optionally joined with `#`; nothing but blanks around the entry. Text may hold
tabs and line breaks and no other control character. A refusal (`ValueError`) names the problem
and its line.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

MAX_BIBTEX_CHARS = 10_000
"""Far above a real entry (a long one is ~1 500 characters), far below what would bloat a page."""

_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f]")
_TYPE = re.compile(r"@([A-Za-z]+)\s*([{(])")
_KEY = re.compile(r"[A-Za-z0-9_:\-./+]+")
_FIELD = re.compile(r"[A-Za-z][A-Za-z0-9_\-]*")
_BARE = re.compile(r"[A-Za-z0-9_\-.:+/]+")
_NOT_ENTRIES = frozenset({"string", "preamble", "comment"})


class _Reader:
    def __init__(self, text: str) -> None:
        self.text = text
        self.pos = 0

    def line(self, pos: int | None = None) -> int:
        return self.text.count("\n", 0, self.pos if pos is None else pos) + 1

    def fail(self, what: str, pos: int | None = None) -> ValueError:
        return ValueError(f"BibTeX line {self.line(pos)}: {what}")

    def blanks(self) -> None:
        while self.pos < len(self.text) and self.text[self.pos].isspace():
            self.pos += 1

    def peek(self) -> str:
        return self.text[self.pos] if self.pos < len(self.text) else ""

    def match(self, pattern: re.Pattern[str]) -> re.Match[str] | None:
        found = pattern.match(self.text, self.pos)
        if found is not None:
            self.pos = found.end()
        return found

    def braced(self) -> None:
        """A `{...}` group, from its opening brace past its closing one (nested braces balanced)."""
        start = self.pos
        depth = 0
        while self.pos < len(self.text):
            char = self.text[self.pos]
            self.pos += 1
            if char == "{":
                depth += 1
            elif char == "}":
                depth -= 1
                if depth == 0:
                    return
        raise self.fail("a '{' is never closed", start)

    def quoted(self) -> None:
        """A `"..."` string; braces inside must balance (a quote inside braces does not end it)."""
        start = self.pos
        self.pos += 1
        depth = 0
        while self.pos < len(self.text):
            char = self.text[self.pos]
            self.pos += 1
            if char == "{":
                depth += 1
            elif char == "}":
                depth -= 1
                if depth < 0:
                    raise self.fail("a '}' inside a quoted value closes nothing", self.pos - 1)
            elif char == '"' and depth == 0:
                return
        raise self.fail('a quoted value (") is never closed', start)

    def value(self, field: str) -> None:
        while True:
            self.blanks()
            char = self.peek()
            if char == "{":
                self.braced()
            elif char == '"':
                self.quoted()
            elif self.match(_BARE) is None:
                raise self.fail(f"field {field!r} has no value ('{{...}}', '\"...\"' or a number)")
            self.blanks()
            if self.peek() != "#":
                return
            self.pos += 1


def check_bibtex(text: str) -> str:
    """`text` without surrounding blanks when it is one valid entry (or empty); else `ValueError`."""
    if len(text) > MAX_BIBTEX_CHARS:
        raise ValueError(f"BibTeX is {len(text)} characters long; at most {MAX_BIBTEX_CHARS} are allowed")
    control = _CONTROL.search(text)
    if control is not None:
        line = text.count("\n", 0, control.start()) + 1
        raise ValueError(f"BibTeX line {line}: control character U+{ord(control.group()):04X} is not allowed")
    text = text.strip()
    if not text:
        return ""
    reader = _Reader(text)
    head = reader.match(_TYPE)
    if head is None:
        raise reader.fail("an entry starts with @type{ (for example @article{ or @inproceedings{)")
    kind, opening = head.group(1), head.group(2)
    if kind.lower() in _NOT_ENTRIES:
        raise reader.fail(f"@{kind} is not a citation entry; give one @article, @inproceedings, @misc, ...")
    closing = "}" if opening == "{" else ")"
    reader.blanks()
    if reader.match(_KEY) is None:
        raise reader.fail("the entry has no citation key after its '{' (e.g. @article{smith2024,)")
    reader.blanks()
    seen: set[str] = set()
    while True:
        char = reader.peek()
        if char == closing:
            reader.pos += 1
            break
        if char != ",":
            raise reader.fail(f"expected ',' or the closing '{closing}' of the entry")
        reader.pos += 1
        reader.blanks()
        if reader.peek() == closing:
            reader.pos += 1
            break
        start = reader.pos
        name = reader.match(_FIELD)
        if name is None:
            raise reader.fail("expected a field name (such as title or author)")
        field = name.group().lower()
        if field in seen:
            raise reader.fail(f"field {field!r} is given twice", start)
        seen.add(field)
        reader.blanks()
        if reader.peek() != "=":
            raise reader.fail(f"field {field!r} has no '=' after its name")
        reader.pos += 1
        reader.value(field)
    if not seen:
        raise reader.fail("the entry has no fields (add at least a title)")
    reader.blanks()
    if reader.pos != len(text):
        raise reader.fail("text after the end of the entry: give exactly one entry")
    return text


def _braced(value: str) -> str:
    """`value` as a BibTeX `{...}` group; its own braces and backslashes become `()` and `/`."""
    return "{" + value.replace("\\", "/").replace("{", "(").replace("}", ")") + "}"


def generated_bibtex(
    *,
    method_id: int,
    name: str,
    authors: Iterable[str],
    year: int,
    url: str,
    note: str,
) -> str:
    """An @misc entry for a method without a citation of its own: key `drivebench<id>`, the method
    name as title, its owners (account names) as authors, `url` (the paper, else code, else the
    method page) and `note`."""
    fields = [("title", name), ("author", " and ".join(authors) or "anonymous"), ("year", str(year))]
    if url:
        fields.append(("url", url))
    fields.append(("note", note))
    body = ",\n".join(f"  {key} = {_braced(value)}" for key, value in fields)
    return f"@misc{{drivebench{method_id},\n{body}\n}}"
