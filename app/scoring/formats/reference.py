"""The reference reader: line by line, every problem with its file line."""

from __future__ import annotations

import numpy as np

from app.scoring.errors import InvalidTrajectoryFile
from app.scoring.formats.exact import _is_float
from app.scoring.formats.layout import (
    _LAYOUTS,
    DuplicateStamps,
    TrajectoryFormat,
    _Layout,
    _NoPoses,
    _Problem,
    _Table,
)
from app.scoring.formats.validation import _build, _line_of
from app.scoring.trajectory import Trajectory
from app.scoring.types import IntArray


def parse_reference(
    text: str,
    fmt: TrajectoryFormat,
    *,
    source: str = "<input>",
    times_ns: IntArray | None = None,
    allow_empty: bool = False,
    duplicates: DuplicateStamps = DuplicateStamps.ERROR,
) -> Trajectory:
    """Parse `text` line by line (the definition of what the formats accept); every problem is an
    `InvalidTrajectoryFile` naming `source` and the 1-based line."""
    layout = _LAYOUTS[fmt]
    table: _Table | None = None
    try:
        table = _slow_table(text, layout)
        return _build(table, layout, times_ns, duplicates)
    except _NoPoses as problem:
        if allow_empty:
            return Trajectory.empty()
        raise InvalidTrajectoryFile(source, problem.problem) from None
    except _Problem as problem:
        raise InvalidTrajectoryFile(source, problem.problem, _line_of(problem, table)) from None


def _content_lines(text: str, layout: _Layout) -> list[tuple[int, list[str]]]:
    """(1-based line number, tokens) of every line holding data, in file order."""
    out: list[tuple[int, list[str]]] = []
    header_allowed = layout.comma
    for number, raw in enumerate(text.split("\n"), start=1):
        line = raw.split("#", 1)[0]
        if layout.comma:
            line = line.replace(",", " ")
        tokens = line.split()
        if not tokens:
            continue
        if header_allowed and tokens[0][:1].isalpha() and not _is_float(tokens[0]):
            header_allowed = False
            continue
        header_allowed = False
        out.append((number, tokens))
    return out


def _slow_table(text: str, layout: _Layout) -> _Table:
    rows = _content_lines(text, layout)
    if not rows:
        raise _NoPoses("empty file: no poses (only blank lines or comments)")
    columns = layout.min_columns if layout.exact_columns else len(rows[0][1])
    if columns < layout.min_columns:
        line, tokens = rows[0]
        raise _Problem(
            f"expected at least {layout.min_columns} comma-separated columns, found {len(tokens)}", line=line
        )
    values = np.empty((len(rows), columns), dtype=np.float64)
    first = 1 if layout.time_digits is not None else 0
    for i, (line, tokens) in enumerate(rows):
        if len(tokens) != columns:
            expected = f"{columns}" if layout.exact_columns else f"{columns} (as on line {rows[0][0]})"
            raise _Problem(f"expected {expected} columns, found {len(tokens)}", line=line)
        for c in range(first, columns):
            try:
                values[i, c] = float(tokens[c])
            except ValueError:
                raise _Problem(f"column {c + 1}: {tokens[c]!r} is not a number", line=line) from None
    time_tokens = [tokens[0] for _, tokens in rows] if layout.time_digits is not None else None
    if time_tokens is not None:
        values[:, 0] = 0.0
    return _Table(time_tokens, values, np.array([line for line, _ in rows], dtype=np.int64))
