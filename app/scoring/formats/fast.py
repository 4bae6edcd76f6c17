"""The fast reader: well-formed files parsed by numpy's C reader, exact times from the bytes of the
time column; anything unusual or invalid is left to the reference reader (`reference.py`)."""

from __future__ import annotations

import io
import warnings

import numpy as np
from numpy.typing import NDArray

from app.scoring.formats.exact import _is_float
from app.scoring.formats.layout import _LAYOUTS, DuplicateStamps, TrajectoryFormat, _Layout, _Problem, _Table
from app.scoring.formats.validation import _build
from app.scoring.trajectory import IntArray, Trajectory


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


def _without_header(body: bytes) -> bytes:
    """EuRoC's first content line may be a header (`timestamp,px,...` without `#`): blank it out
    (keeping its newline), as the reference reader skips it."""
    pos = 0
    while True:
        end = body.find(b"\n", pos)
        line = body[pos : end if end >= 0 else len(body)]
        tokens = line.split(b"#", 1)[0].replace(b",", b" ").split()
        if tokens:
            first = tokens[0].decode("ascii")
            if first[:1].isalpha() and not _is_float(first):
                return body[:pos] + (body[end:] if end >= 0 else b"")
            return body
        if end < 0:
            return body
        pos = end + 1


def _fast_table(data: bytes, layout: _Layout) -> _Table:
    """Parse a well-formed ASCII file with numpy's C reader (`np.loadtxt`); `_FastPathMiss` for
    anything else, which the reference reader then reads (and locates the problem in).

    The numbers come from `np.loadtxt` (comments, blank lines and the column count handled in C);
    the time column's bytes are gathered at the line starts (`_first_tokens`) and converted to
    integers exactly (`_exact_time_ints`). The table carries no line numbers: a file that fails
    validation is read again by the reference reader, which names the line.
    """
    if not data.isascii() or (b"\r" in data and data.count(b"\r") != data.count(b"\r\n")):
        raise _FastPathMiss  # non-ASCII text (the reference reader checks UTF-8), lone CR
    body = _without_header(data) if layout.comma else data
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "input contained no data" is a warning
        try:
            values = np.loadtxt(
                io.BytesIO(body),
                dtype=np.float64,
                comments="#",
                delimiter="," if layout.comma else None,
                ndmin=2,
                encoding="ascii",
            )
        except (ValueError, UserWarning):
            raise _FastPathMiss from None
    rows, columns = values.shape
    if rows == 0 or columns < layout.min_columns or (layout.exact_columns and columns != layout.min_columns):
        raise _FastPathMiss
    if layout.time_digits is None:
        return _Table(None, values, None)
    tokens = _first_tokens(body, rows, comma=layout.comma)
    if tokens is None:
        raise _FastPathMiss  # a line starts with whitespace, or a time token is very long
    t_ns = _exact_time_ints(tokens, layout.time_digits)
    if t_ns is None:
        texts = [token.decode("ascii") for token in tokens.view(f"S{tokens.shape[1]}").ravel().tolist()]
        return _Table(texts, values, None)
    return _Table(None, values, None, t_ns)


_TOKEN_WINDOW = 32
_SPACE, _HASH, _COMMA, _NEWLINE = 32, 35, 44, 10


def _first_tokens(body: bytes, rows: int, *, comma: bool) -> NDArray[np.uint8] | None:
    """(rows, W) bytes of the first token of each content line, NUL-padded; None when a line
    starts with whitespace, the content lines are not `rows`, or a token exceeds W bytes.

    Content lines are those not starting with a newline or `#`. Line starts come from the newline
    positions, the W bytes after each from a sliding-window view of the buffer (one gather of
    `rows` rows, no per-line Python)."""
    arr = np.frombuffer(body, dtype=np.uint8)
    newlines = np.flatnonzero(arr == _NEWLINE)
    line_starts = np.concatenate(([0], newlines + 1))
    line_starts = line_starts[line_starts < arr.size]
    first = arr[line_starts]
    if bool(np.any((first <= _SPACE) & (first != _NEWLINE))):
        return None  # leading whitespace or a whitespace-only line: the reference reader decides
    starts = line_starts[(first != _NEWLINE) & (first != _HASH)]
    if starts.size != rows:
        return None
    W = _TOKEN_WINDOW
    block = np.empty((starts.size, W), dtype=np.uint8)
    n_inside = int(np.searchsorted(starts, arr.size - W, side="right"))  # starts are increasing
    if n_inside:
        block[:n_inside] = np.lib.stride_tricks.sliding_window_view(arr, W)[starts[:n_inside]]
    for k in range(n_inside, starts.size):  # the last few lines of the file
        block[k] = np.frombuffer(body[starts[k] : starts[k] + W].ljust(W, b" "), dtype=np.uint8)
    is_end = (block <= _SPACE) | (block == _HASH)
    if comma:
        is_end |= block == _COMMA
    ends = np.argmax(is_end, axis=1)
    if not bool(is_end[np.arange(starts.size), ends].all()):
        return None  # no separator within W bytes
    np.multiply(block, np.arange(W) < ends[:, None], out=block)  # NUL after each token
    return block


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
