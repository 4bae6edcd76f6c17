"""The vectorised reader: well-formed files parsed on their bytes; `_FastPathMiss` otherwise."""

from __future__ import annotations

import re
import warnings

import numpy as np
from numpy.typing import NDArray

from app.scoring.formats.layout import _Layout, _Table
from app.scoring.trajectory import IntArray


class _FastPathMiss(Exception):
    """The vectorised parser met input it does not handle; the line parser takes over."""


_MAX_SPLICED_COMMENTS = 64
_EUROC_HEADER = re.compile(rb"\A(\s*)(?![nN][aA][nN]|[iI][nN][fF])[A-Za-z_][^\n]*")


def _strip_comments(data: bytes) -> bytes:
    """Drop `#` to end of line (keeping the newline, so line numbers stay); one pass over the
    buffer for the usual few comments (a header), a regex for many."""
    pieces: list[bytes] = []
    pos = 0
    while True:
        hash_at = data.find(b"#", pos)
        if hash_at < 0:
            break
        if len(pieces) >= _MAX_SPLICED_COMMENTS:
            return re.sub(rb"#[^\n]*", b"", data)
        pieces.append(data[pos:hash_at])
        end = data.find(b"\n", hash_at)
        if end < 0:
            pos = len(data)
            break
        pos = end
    if not pieces:
        return data
    pieces.append(data[pos:])
    return b"".join(pieces)


def _fast_table(data: bytes, layout: _Layout) -> _Table:
    """Vectorised parse of well-formed files; `_FastPathMiss` for anything else.

    Every newline is turned into a NaN marker (" nan\n") before one `np.fromstring` pass, so the
    markers give the number of tokens on every file line; files that contain NaN or inf text are
    left to the line parser. The time column's bytes are gathered at the line starts
    (`_first_tokens`) and converted to integers exactly (`_exact_time_ints`).
    """
    body = _strip_comments(data)
    if layout.comma:
        body = body.replace(b",", b" ")
        header = _EUROC_HEADER.match(body)
        if header is not None:
            body = header.group(1) + body[header.end() :]
    if any(letter in body for letter in (b"n", b"N", b"i", b"I")):
        raise _FastPathMiss
    marked = body.replace(b"\n", b" nan\n") + b" nan"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            flat = np.fromstring(marked, dtype=np.float64, sep=" ")
        except (ValueError, DeprecationWarning):
            raise _FastPathMiss from None
    del marked
    is_marker = np.isnan(flat)
    markers = np.flatnonzero(is_marker)
    counts = np.diff(markers, prepend=-1) - 1  # tokens on file line k + 1
    content = np.flatnonzero(counts)
    if content.size == 0:
        raise _FastPathMiss
    columns = layout.min_columns if layout.exact_columns else int(counts[content[0]])
    if columns < layout.min_columns or np.any(counts[content] != columns):
        raise _FastPathMiss  # the line parser names the line and the problem
    if int(content[-1]) == content.size - 1:
        # no blank line before the last row: rows are `columns` numbers and a marker each, so a
        # strided view of the numbers needs no copy
        values = flat[: content.size * (columns + 1)].reshape(content.size, columns + 1)[:, :columns]
    else:
        values = flat[~is_marker].reshape(content.size, columns)
    lines = content + 1
    if layout.time_digits is None:
        return _Table(None, values, lines)
    tokens = _first_tokens(body, content)
    if tokens is None:
        raise _FastPathMiss  # a line starts with whitespace, or a time token is very long
    t_ns = _exact_time_ints(tokens, layout.time_digits)
    if t_ns is None:
        texts = [token.decode("ascii") for token in tokens.view(f"S{tokens.shape[1]}").ravel().tolist()]
        return _Table(texts, values, lines)
    return _Table(None, values, lines, t_ns)


_TOKEN_WINDOW = 32


def _first_tokens(body: bytes, content: IntArray) -> NDArray[np.uint8] | None:
    """(R, W) bytes of the first token of each content line (0-based line numbers `content`),
    NUL-padded; None when a content line starts with whitespace or a token exceeds W bytes.

    Line starts come from the newline positions, the W bytes after each from a sliding-window view
    of the buffer (one gather of R rows, no per-line Python)."""
    arr = np.frombuffer(body, dtype=np.uint8)
    newlines = np.flatnonzero(arr == 10)
    line_starts = np.concatenate(([0], newlines + 1))
    starts = line_starts[content]
    W = _TOKEN_WINDOW
    rows = np.empty((starts.size, W), dtype=np.uint8)
    n_inside = int(np.searchsorted(starts, arr.size - W, side="right"))  # starts are increasing
    if n_inside:
        rows[:n_inside] = np.lib.stride_tricks.sliding_window_view(arr, W)[starts[:n_inside]]
    for k in range(n_inside, starts.size):  # the last few lines of the file
        rows[k] = np.frombuffer(body[starts[k] : starts[k] + W].ljust(W, b" "), dtype=np.uint8)
    is_space = rows <= 32
    if bool(is_space[:, 0].any()):
        return None
    ends = np.argmax(is_space, axis=1)
    if not bool(is_space[np.arange(starts.size), ends].all()):
        return None  # no separator within W bytes
    np.multiply(rows, np.arange(W) < ends[:, None], out=rows)  # NUL after each token
    return rows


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
