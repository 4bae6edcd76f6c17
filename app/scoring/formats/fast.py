"""The fast reader: well-formed files parsed by numpy's C reader, exact times from the bytes of the
time column; anything unusual or invalid is left to the reference reader (`reference.py`)."""

from __future__ import annotations

import io
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.scoring.formats.exact import _is_float
from app.scoring.formats.layout import _LAYOUTS, DuplicateStamps, TrajectoryFormat, _Layout, _Problem, _Table
from app.scoring.formats.validation import _build
from app.scoring.trajectory import Trajectory
from app.scoring.types import IntArray


class _FastPathMiss(Exception):
    """The vectorised parser met input it does not handle; the line parser takes over."""


def parse_fast(
    data: bytes,
    fmt: TrajectoryFormat,
    *,
    times_ns: IntArray | None = None,
    duplicates: DuplicateStamps = DuplicateStamps.ERROR,
) -> Trajectory | None:
    """The trajectory in `data` (BOM and NUL already handled by the caller), or None when this
    reader declines the file or finds it invalid: the reference reader then reads it and, for an
    invalid file, names the line. When it returns a trajectory, it is the reference reader's."""
    layout = _LAYOUTS[fmt]
    try:
        return _build(_fast_table(data, layout), layout, times_ns, duplicates)
    except (_FastPathMiss, _Problem):
        return None


def _first_content(body: bytes, *, comma: bool) -> tuple[bytes, int]:
    """`body` with EuRoC's header line blanked out (a first content line such as `timestamp,px,...`
    without `#`, which the reference reader skips; its newline is kept), and the number of tokens
    on the first data line (0 when there is none)."""
    pos = 0
    header_allowed = comma
    while True:
        end = body.find(b"\n", pos)
        line = body[pos : end if end >= 0 else len(body)]
        content = line.split(b"#", 1)[0]
        tokens = (content.replace(b",", b" ") if comma else content).split()
        if tokens:
            first = tokens[0].decode("ascii")
            if header_allowed and first[:1].isalpha() and not _is_float(first):
                body = body[:pos] + (body[end:] if end >= 0 else b"")
                header_allowed = False
                end = pos  # the blanked line is now empty: go on from its newline
            else:
                return body, len(tokens)
        if end < 0:
            return body, 0
        pos = end + 1


_TOKEN_WINDOW = 32
"""Bytes kept of each time token; a longer token is left to the reference reader."""


def _fast_table(data: bytes, layout: _Layout) -> _Table:
    """Parse a well-formed ASCII file with numpy's C reader (`np.loadtxt`); `_FastPathMiss` for
    anything else, which the reference reader then reads (and locates the problem in).

    One `np.loadtxt` pass (comments, blank lines and the column count handled in C) reads the time
    column as bytes and the others as floats (a structured dtype); the time text is then converted
    to integers exactly (`_exact_time_ints`). The table carries no line numbers: a file that fails
    validation is read again by the reference reader, which names the line.
    """
    if not data.isascii() or (b"\r" in data and data.count(b"\r") != data.count(b"\r\n")):
        raise _FastPathMiss  # non-ASCII text (the reference reader checks UTF-8), lone CR
    body, first_columns = _first_content(data, comma=layout.comma)
    columns = layout.min_columns if layout.exact_columns else first_columns
    if first_columns == 0 or columns < layout.min_columns:
        raise _FastPathMiss
    W = _TOKEN_WINDOW
    dtype: np.dtype[Any] = np.dtype(np.float64)
    if layout.time_digits is not None:
        dtype = np.dtype([("t", f"S{W}"), *((f"c{c}", np.float64) for c in range(1, columns))])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "input contained no data" is a warning
        try:
            table: NDArray[Any] = np.loadtxt(
                io.BytesIO(body),
                dtype=dtype,
                comments="#",
                delimiter="," if layout.comma else None,
                ndmin=1 if layout.time_digits is not None else 2,
                encoding="ascii",
            )
        except (ValueError, UserWarning):
            raise _FastPathMiss from None
    rows = table.shape[0]
    if rows == 0:
        raise _FastPathMiss
    if layout.time_digits is None:
        if table.shape[1] != columns:
            raise _FastPathMiss
        return _Table(None, table, None)
    values = np.empty((rows, columns), dtype=np.float64)
    values[:, 0] = 0.0  # the time column: exact integers below
    for c in range(1, columns):
        values[:, c] = table[f"c{c}"]
    tokens = np.ascontiguousarray(table["t"]).view(np.uint8).reshape(rows, W)
    if bool(tokens[:, W - 1].any()) or (layout.comma and bool((tokens[:, 0] == _SPACE).any())):
        raise _FastPathMiss  # a time token that may have been cut at W bytes; " 123," in a CSV
    t_ns = _exact_time_ints(tokens, layout.time_digits)
    if t_ns is None:
        texts = [token.decode("ascii") for token in table["t"].tolist()]
        return _Table(texts, values, None)
    return _Table(None, values, None, t_ns)


_SPACE = 32


def _exact_time_ints(M: NDArray[np.uint8], digits: int) -> IntArray | None:
    """(N, W) NUL-padded plain unsigned decimals (digits, at most one point, at most `digits`
    decimals) -> exact int64 of value * 10^digits, vectorised on the bytes; None when some token
    needs the general path.

    Tokens are grouped by (length, position of the point) — one group for fixed-format files — and
    each group's integer and fraction digits are cut out as byte columns and combined by Horner's
    rule in int64.
    """
    width = M.shape[1]
    if M.shape[0] == 0:
        return None
    S = np.ascontiguousarray(M).view(f"S{width}").ravel()
    length = np.strings.str_len(S)
    dot = np.strings.find(S, b".")
    key = length * 64 + (dot + 1)
    groups = [int(key[0])] if bool(np.all(key == key[0])) else np.unique(key).tolist()
    if len(groups) > 64:
        return None
    scale = 10**digits
    out = np.empty(S.size, dtype=np.int64)
    for group in groups:
        rows: NDArray[np.intp] | slice = slice(None) if len(groups) == 1 else np.flatnonzero(key == group)
        size, point = divmod(group, 64)
        point -= 1  # -1: no point
        n_int = size if point < 0 else point
        n_frac = 0 if point < 0 else size - point - 1
        if n_int == 0 or n_int > 19 or n_frac > digits:
            return None  # ".5", beyond int64, or finer than a nanosecond (rounding: general path)
        block = np.ascontiguousarray(M[rows, :size].T)  # (size, n): each digit position contiguous
        int_digits = block[:n_int]
        frac_digits = block[point + 1 :] if point >= 0 else block[:0]
        if not (_all_digits(int_digits) and _all_digits(frac_digits)):
            return None  # signs, exponents, underscores, several points
        whole = _horner(int_digits[: min(n_int, 18)])
        if n_int == 19:  # the 19th digit may overflow int64: check before the last step
            last = int_digits[18].astype(np.int64) - 48
            if np.any(whole > (np.iinfo(np.int64).max - last) // 10):
                return None
            whole = whole * 10 + last
        if np.any(whole > np.iinfo(np.int64).max // scale - 1):
            return None
        value = whole * scale
        if n_frac:
            value += _horner(frac_digits) * 10 ** (digits - n_frac)
        out[rows] = value
    return out


def _all_digits(rows: NDArray[np.uint8]) -> bool:
    return bool(np.all((rows >= 48) & (rows <= 57)))


def _horner(rows: NDArray[np.uint8]) -> IntArray:
    """(k, n) validated ASCII digits, most significant first -> (n,) int64, one row at a time
    (much faster than numpy's bytes -> int cast, which parses each string in Python)."""
    value = np.zeros(rows.shape[1], dtype=np.int64)
    for row in rows:
        value = value * 10 + (row - 48)
    return value
