"""Trajectory file formats: read and validate at the boundary, write exactly (DESIGN.md §4.1).

Formats (one pose per line; blank lines and `#` comments ignored):

- `tum`   `t x y z qx qy qz qw`, t in decimal seconds, any whitespace.
- `kitti` 12 numbers, the row-major 3x4 `[R | t]` of `T_WC`; row i is image i of the session, so
          the timestamps come from a times file or the session's image timestamps (`times_ns`).
- `euroc` CSV `timestamp_ns, px, py, pz, qw, qx, qy, qz[, ...]` (extra columns, as in EuRoC's
          ground truth with velocities and biases, are ignored); a first header line is allowed.
- `drive` `t_us x y z qw qx qy qz`, t in decimal microseconds (DRIVE's internal files).

Timestamps become int64 nanoseconds straight from the decimal text (split at the point, never through
a float). Every problem raises `InvalidTrajectoryFile` naming the file, the 1-based line and what is
wrong. Parsing is vectorised on the file's bytes: one `np.fromstring` pass converts every number
(newlines turned into NaN markers, so the number of columns of every line is checked exactly), and
the time column's bytes are gathered at the line starts and converted to integers digit column by
digit column. Only when that fast path meets something unusual (leading whitespace, NaN text, a bad
line) does the line-by-line parser take over; it accepts the same files and produces the precise
error messages.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from enum import StrEnum
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from app.scoring.errors import InvalidTrajectoryFile
from app.scoring.trajectory import Trajectory
from app.scoring.types import FloatArray, IntArray

QUAT_NORM_TOLERANCE = 1e-3
"""|q| must lie within this of 1; such quaternions are renormalised, others rejected."""

ROTATION_ORTHONORMAL_TOLERANCE = 1e-3
"""KITTI rows: max |RᵀR − I| allowed before a rotation is rejected (then re-orthonormalised)."""

MAX_MEDIAN_STEP_S = 3600.0
"""A median step above an hour between poses means the times are not in the unit the format says."""

MAX_SECONDS = 1e11
"""An all-integer timestamps file with a value at or beyond this (year ~5100) is in nanoseconds."""


class TrajectoryFormat(StrEnum):
    TUM = "tum"
    KITTI = "kitti"
    EUROC = "euroc"
    DRIVE = "drive"


@dataclass(frozen=True)
class _Layout:
    name: str
    min_columns: int
    exact_columns: bool
    comma: bool
    time_digits: int | None  # decimal digits from the file's time unit to ns; None: no time column
    time_unit: str
    position_cols: tuple[int, int, int]
    quat_cols_xyzw: tuple[int, int, int, int]  # file columns holding x, y, z, w


_LAYOUTS = {
    TrajectoryFormat.TUM: _Layout("TUM", 8, True, False, 9, "seconds", (1, 2, 3), (4, 5, 6, 7)),
    TrajectoryFormat.EUROC: _Layout("EuRoC", 8, False, True, 0, "nanoseconds", (1, 2, 3), (5, 6, 7, 4)),
    TrajectoryFormat.DRIVE: _Layout("DRIVE", 8, True, False, 3, "microseconds", (1, 2, 3), (5, 6, 7, 4)),
    TrajectoryFormat.KITTI: _Layout("KITTI", 12, True, False, None, "", (3, 7, 11), (0, 0, 0, 0)),
}


class _Problem(Exception):
    """A problem at row `row` (0-based data row) or at file line `line`; turned into a file error."""

    def __init__(self, problem: str, *, row: int | None = None, line: int | None = None) -> None:
        super().__init__(problem)
        self.problem = problem
        self.row = row
        self.line = line


class _NoPoses(_Problem):
    """The file holds no data line at all (only blank lines and comments)."""


class _FastPathMiss(Exception):
    """The vectorised parser met input it does not handle; the line parser takes over."""


@dataclass(frozen=True)
class _Table:
    """Parsed rows before validation: time text (or exact times) and the (N, C) float columns."""

    time_tokens: list[str] | None
    values: FloatArray
    lines: IntArray  # 1-based file line of each row
    t_ns: IntArray | None = None  # exact times when the fast path already converted them


def as_format(fmt: TrajectoryFormat | str) -> TrajectoryFormat:
    try:
        return TrajectoryFormat(str(fmt).lower())
    except ValueError:
        choices = ", ".join(f.value for f in TrajectoryFormat)
        raise InvalidTrajectoryFile(
            "<format>", f"unknown trajectory format {fmt!r} (one of {choices})"
        ) from None


# ---------------------------------------------------------------------------------------------
# Exact decimal -> integer conversion


_PLAIN_DECIMAL = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)\Z")


def _decimal_token_to_int(token: str, digits: int) -> int:
    """One decimal token -> int(value * 10^digits), exact.

    Rounds half to even beyond nanosecond resolution. Raises ValueError for non-numbers.
    """
    try:
        value = Decimal(token)
    except InvalidOperation:
        raise ValueError(token) from None
    if not value.is_finite():
        raise ValueError(token)
    return int((value.scaleb(digits)).to_integral_value(rounding=ROUND_HALF_EVEN))


def _decimal_tokens_to_int(tokens: list[str], digits: int, unit: str = "seconds") -> IntArray:
    """Decimal strings -> int64 of value * 10^digits, exactly; vectorised for plain decimals.

    Raises `_Problem(row=i)` naming the first token that is not a number or overflows int64.
    """
    n = len(tokens)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    try:
        arr = np.array(tokens, dtype="S")
    except UnicodeEncodeError:
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    if arr.dtype.itemsize > 40:
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    negative = np.strings.startswith(arr, b"-")
    body = np.strings.lstrip(arr, b"+-")
    int_part, _, frac_part = np.strings.partition(body, b".")
    frac_len = np.strings.str_len(frac_part)
    odd = (
        (frac_len > digits)
        | (np.strings.str_len(int_part) > 18)
        | ((np.strings.str_len(arr) - np.strings.str_len(body)) > 1)
    )
    if odd.any():
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    int_part = np.where(np.strings.str_len(int_part) == 0, b"0", int_part)
    if digits > 0:
        frac_part = np.strings.ljust(frac_part, digits, b"0")
    if not (np.strings.isdigit(int_part).all() and (digits == 0 or np.strings.isdigit(frac_part).all())):
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    if np.any((np.strings.str_len(body) == 0) | (body == b".")):
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    whole = int_part.astype(np.int64)
    scale = 10**digits
    if np.any(whole > (np.iinfo(np.int64).max // scale) - 1):
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    out = whole * scale
    if digits > 0:
        out += frac_part.astype(np.int64)
    return np.where(negative, -out, out)


def _decimal_tokens_to_int_slow(tokens: list[str], digits: int, unit: str) -> IntArray:
    limit = np.iinfo(np.int64).max
    out = np.empty(len(tokens), dtype=np.int64)
    for i, token in enumerate(tokens):
        if not _PLAIN_DECIMAL.match(token) and not _is_finite_number(token):
            raise _Problem(f"timestamp {token!r} is not a finite decimal number", row=i)
        if digits == 0 and ("e" in token or "E" in token):
            # e.g. 1.537165e+18: an integer value, but its digits were rounded away when written
            raise _Problem(
                f"timestamp {token!r} is in exponent notation: integer {unit} must be written out in full",
                row=i,
            )
        if digits == 0 and "." in token.lstrip("+-").rstrip("0").rstrip("."):
            raise _Problem(f"timestamp {token!r} has a fraction: it looks like seconds, not {unit}", row=i)
        value = _decimal_token_to_int(token, digits)
        if abs(value) > limit:
            raise _Problem(
                f"timestamp {token!r} is too large for {unit}: is it in nanoseconds or microseconds?",
                row=i,
            )
        out[i] = value
    return out


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _is_finite_number(token: str) -> bool:
    try:
        return math.isfinite(float(token))
    except ValueError:
        return False


# ---------------------------------------------------------------------------------------------
# Tokenising: fast vectorised path and the line-by-line reference path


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


# ---------------------------------------------------------------------------------------------
# Validation shared by both paths


def _check_times(t_ns: IntArray, layout: _Layout) -> None:
    if t_ns.size >= 2:
        step = np.diff(t_ns)
        bad = np.flatnonzero(step <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            kind = "duplicate" if step[i - 1] == 0 else "decreasing"
            raise _Problem(f"{kind} timestamp: timestamps must be strictly increasing", row=i)
    if t_ns.size >= 2:
        median_step = float(np.median(np.diff(t_ns)))
        if layout.time_digits == 9 and median_step > MAX_MEDIAN_STEP_S * 1e9:
            raise _Problem(
                f"timestamps look like microseconds or nanoseconds (median step {median_step / 1e9:g} s); "
                f"{layout.name} expects seconds",
                row=1,
            )
        if layout.time_digits == 0 and median_step < 1_000:
            raise _Problem(
                f"timestamps look like seconds (median step {median_step:g} ns); "
                f"{layout.name} expects integer nanoseconds",
                row=1,
            )
        if layout.time_digits == 3 and median_step < 1_000:
            raise _Problem(
                f"timestamps look like seconds (median step {median_step / 1000:g} us); "
                f"{layout.name} expects microseconds",
                row=1,
            )


def _normalised_quaternions(q: FloatArray) -> FloatArray:
    norm = np.sqrt(np.einsum("ij,ij->i", q, q))
    bad = np.flatnonzero(~(np.abs(norm - 1.0) <= QUAT_NORM_TOLERANCE))
    if bad.size:
        i = int(bad[0])
        if norm[i] == 0.0:
            raise _Problem("zero quaternion", row=i)
        raise _Problem(f"quaternion norm {norm[i]:.6g} is not within {QUAT_NORM_TOLERANCE:g} of 1", row=i)
    return q / norm[:, None]


def _kitti_rotations(values: FloatArray) -> FloatArray:
    from app.scoring.geometry import matrix_to_quat

    R = values.reshape(-1, 3, 4)[:, :, :3]
    gram = np.einsum("nki,nkj->nij", R, R) - np.eye(3)
    err = np.abs(gram).reshape(-1, 9).max(axis=1)
    det = np.linalg.det(R)
    bad = np.flatnonzero(~(err <= ROTATION_ORTHONORMAL_TOLERANCE) | ~(det > 0.0))
    if bad.size:
        i = int(bad[0])
        what = (
            "a reflection (det < 0)" if det[i] <= 0 and err[i] <= 1e-3 else f"not orthonormal ({err[i]:.3g})"
        )
        raise _Problem(f"rotation part is {what}", row=i)
    # Nearest rotation through the quaternion (scipy uses Shepperd / Markley): exact for clean input.
    return matrix_to_quat(R)


def _build(table: _Table, layout: _Layout, times_ns: IntArray | None) -> Trajectory:
    values = table.values
    n = values.shape[0]
    data_cols = values[:, 1:] if layout.time_digits is not None else values
    finite = np.isfinite(data_cols).all(axis=1)
    if not finite.all():
        raise _Problem("NaN or infinite value", row=int(np.flatnonzero(~finite)[0]))
    if layout.time_digits is None:
        if times_ns is None:
            raise _Problem(
                "KITTI files carry no timestamps: give a times file (--times / --ref-times / --est-times) "
                "or the session's image timestamps"
            )
        times = np.asarray(times_ns, dtype=np.int64)
        if n > times.shape[0]:
            raise _Problem(
                f"{n} poses but only {times.shape[0]} timestamps: row i must be image i", row=times.shape[0]
            )
        t_ns = times[:n]
        positions = values[:, list(layout.position_cols)]
        quat = _kitti_rotations(values)
    else:
        if table.t_ns is not None:
            t_ns = table.t_ns
        else:
            assert table.time_tokens is not None
            t_ns = _decimal_tokens_to_int(table.time_tokens, layout.time_digits, layout.time_unit)
        positions = values[:, list(layout.position_cols)]
        quat = _normalised_quaternions(values[:, list(layout.quat_cols_xyzw)])
    _check_times(t_ns, layout)
    return Trajectory.create(t_ns, positions, quat)


def _line_of(problem: _Problem, table: _Table | None) -> int | None:
    if problem.line is not None:
        return problem.line
    if problem.row is None or table is None:
        return None
    return int(table.lines[problem.row]) if problem.row < len(table.lines) else None


def _without_bom(data: str | bytes) -> str | bytes:
    """Drop a leading UTF-8 byte-order mark (Windows editors write one)."""
    if isinstance(data, str):
        return data[1:] if data.startswith("\ufeff") else data
    return data[3:] if data.startswith(b"\xef\xbb\xbf") else data


def _decode(data: str | bytes, source: str) -> str:
    if isinstance(data, str):
        return data
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InvalidTrajectoryFile(source, "not UTF-8 text", line) from None


def parse_trajectory(
    text: str | bytes,
    fmt: TrajectoryFormat | str = "tum",
    *,
    source: str = "<input>",
    times_ns: IntArray | None = None,
    allow_empty: bool = False,
) -> Trajectory:
    """Parse and validate trajectory text of format `fmt`.

    `times_ns` (int64 ns, one per image) is required for KITTI (row i gets `times_ns[i]`) and
    ignored otherwise. A file with no pose (only blank lines and comments) is an error unless
    `allow_empty`, which returns a 0-pose trajectory: a place recognizer that localized no frame
    gives such a file, and it is a valid answer (N_p = 0). Raises
    `InvalidTrajectoryFile(source, problem, line)` for any bad input.
    """
    layout = _LAYOUTS[as_format(fmt)]
    data: bytes | None
    text = _without_bom(text)
    if isinstance(text, str):
        try:
            data = text.encode("utf-8")
        except UnicodeEncodeError:  # lone surrogates: only the line parser can say where
            data = None
    else:
        data = bytes(text)
    if data is not None and b"\x00" in data:
        line = data.count(b"\n", 0, data.index(b"\x00")) + 1
        raise InvalidTrajectoryFile(source, "binary data (NUL byte), not a text trajectory file", line)
    if isinstance(text, str) and "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise InvalidTrajectoryFile(source, "binary data (NUL byte), not a text trajectory file", line)
    table: _Table | None = None
    try:
        try:
            if data is None:
                raise _FastPathMiss
            table = _fast_table(data, layout)
        except _FastPathMiss:
            table = _slow_table(text if isinstance(text, str) else _decode(text, source), layout)
        return _build(table, layout, times_ns)
    except _NoPoses as problem:
        if allow_empty:
            return Trajectory.empty()
        raise InvalidTrajectoryFile(source, problem.problem) from None
    except _Problem as problem:
        raise InvalidTrajectoryFile(source, problem.problem, _line_of(problem, table)) from None


def read_trajectory(
    path: str | Path,
    fmt: TrajectoryFormat | str = "tum",
    *,
    times_ns: IntArray | None = None,
    allow_empty: bool = False,
) -> Trajectory:
    """Read a trajectory file; see `parse_trajectory`."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InvalidTrajectoryFile(path, f"cannot read: {exc.strerror or exc}") from None
    return parse_trajectory(data, fmt, source=str(path), times_ns=times_ns, allow_empty=allow_empty)


# ---------------------------------------------------------------------------------------------
# Timestamp files (KITTI times.txt, DRIVE image_timestamps.txt)


def parse_timestamps(text: str | bytes, *, source: str = "<input>") -> IntArray:
    """One timestamp per line -> int64 ns. Seconds vs nanoseconds is detected from the text.

    Tokens with a decimal point or exponent are seconds (KITTI's `times.txt` writes `1.036630e-01`).
    All-integer files are nanoseconds when they look like it (a value >= 1e11 or a median step >=
    1000), else whole seconds. Stamps must be strictly increasing.
    """
    text = _decode(_without_bom(text), source)
    rows: list[tuple[int, str]] = []
    for number, raw in enumerate(text.split("\n"), start=1):
        tokens = raw.split("#", 1)[0].split()
        if not tokens:
            continue
        if len(tokens) != 1:
            raise InvalidTrajectoryFile(source, f"expected 1 timestamp per line, found {len(tokens)}", number)
        rows.append((number, tokens[0]))
    if not rows:
        raise InvalidTrajectoryFile(source, "empty file: no timestamps")
    tokens = [token for _, token in rows]
    integral = all(token.lstrip("+-").isdigit() for token in tokens)
    try:
        if integral:
            as_int = _decimal_tokens_to_int(tokens, 0)
            looks_ns = as_int.size > 0 and (
                int(np.abs(as_int).max()) >= MAX_SECONDS
                or (as_int.size >= 2 and float(np.median(np.diff(as_int))) >= 1000)
            )
            t_ns = as_int if looks_ns else as_int * 1_000_000_000
        else:
            t_ns = _decimal_tokens_to_int(tokens, 9)
        step = np.diff(t_ns)
        bad = np.flatnonzero(step <= 0)
        if bad.size:
            kind = "duplicate" if step[bad[0]] == 0 else "decreasing"
            raise _Problem(f"{kind} timestamp: timestamps must be strictly increasing", row=int(bad[0]) + 1)
    except _Problem as problem:
        line = rows[problem.row][0] if problem.row is not None else None
        raise InvalidTrajectoryFile(source, problem.problem, line) from None
    return t_ns


def read_timestamps(path: str | Path) -> IntArray:
    """Read a timestamps file; see `parse_timestamps`."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InvalidTrajectoryFile(path, f"cannot read: {exc.strerror or exc}") from None
    return parse_timestamps(data, source=str(path))


# ---------------------------------------------------------------------------------------------
# Writing


def _ns_to_decimal(t_ns: IntArray, digits: int) -> list[str]:
    """int64 ns -> exact decimal strings in units of 10^digits ns (9: seconds, 3: us, 0: ns)."""
    if digits == 0:
        return [str(t) for t in t_ns.tolist()]
    scale = 10**digits
    out = []
    for t in t_ns.tolist():
        sign = "-" if t < 0 else ""
        whole, frac = divmod(abs(t), scale)
        out.append(f"{sign}{whole}.{frac:0{digits}d}")
    return out


def format_trajectory(traj: Trajectory, fmt: TrajectoryFormat | str = "tum") -> str:
    """Text of `traj` in `fmt`: exact timestamps, shortest round-trip (repr) floats.

    KITTI output holds no timestamps (write them separately with `format_timestamps`).
    """
    f = as_format(fmt)
    p = traj.positions.tolist()
    q = traj.quat_xyzw.tolist()
    lines: list[str] = []
    if f is TrajectoryFormat.KITTI:
        from app.scoring.geometry import quat_to_matrix

        R = quat_to_matrix(traj.quat_xyzw) if len(traj) else np.zeros((0, 3, 3))
        M = np.concatenate([R, traj.positions[:, :, None]], axis=2).reshape(-1, 12).tolist()
        lines = [" ".join(repr(v) for v in row) for row in M]
    elif f is TrajectoryFormat.TUM:
        stamps = _ns_to_decimal(traj.t_ns, 9)
        lines = [
            f"{t} {x!r} {y!r} {z!r} {qx!r} {qy!r} {qz!r} {qw!r}"
            for t, (x, y, z), (qx, qy, qz, qw) in zip(stamps, p, q, strict=True)
        ]
    elif f is TrajectoryFormat.EUROC:
        stamps = _ns_to_decimal(traj.t_ns, 0)
        lines = ["#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w [],q_x [],q_y [],q_z []"]
        lines += [
            f"{t},{x!r},{y!r},{z!r},{qw!r},{qx!r},{qy!r},{qz!r}"
            for t, (x, y, z), (qx, qy, qz, qw) in zip(stamps, p, q, strict=True)
        ]
    else:
        stamps = _ns_to_decimal(traj.t_ns, 3)
        lines = [
            f"{t} {x!r} {y!r} {z!r} {qw!r} {qx!r} {qy!r} {qz!r}"
            for t, (x, y, z), (qx, qy, qz, qw) in zip(stamps, p, q, strict=True)
        ]
    return "\n".join(lines) + "\n"


def format_timestamps(t_ns: NDArray[np.integer], unit: str = "s") -> str:
    """One stamp per line, exact: `unit` "s" (decimal seconds) or "ns" (integers)."""
    digits = 9 if unit == "s" else 0
    return "\n".join(_ns_to_decimal(np.asarray(t_ns, dtype=np.int64), digits)) + "\n"


def write_trajectory(path: str | Path, traj: Trajectory, fmt: TrajectoryFormat | str = "tum") -> None:
    Path(path).write_text(format_trajectory(traj, fmt), encoding="utf-8")
