"""Reading trajectory and timestamp files: the fast reader, falling back to the reference reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from app.scoring.errors import InvalidTrajectoryFile
from app.scoring.formats.exact import _decimal_tokens_to_int
from app.scoring.formats.fast import parse_fast
from app.scoring.formats.layout import (
    MAX_SECONDS,
    DuplicateStamps,
    TrajectoryFormat,
    _Problem,
    as_format,
)
from app.scoring.formats.reference import parse_reference
from app.scoring.trajectory import Trajectory
from app.scoring.types import IntArray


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
    duplicates: DuplicateStamps | str = DuplicateStamps.ERROR,
) -> Trajectory:
    """Parse and validate trajectory text of format `fmt`.

    `times_ns` (int64 ns, one per image) is required for KITTI (row i gets `times_ns[i]`) and
    ignored otherwise. A file with no pose (only blank lines and comments) is an error unless
    `allow_empty`, which returns a 0-pose trajectory: a place recognizer that localized no frame
    gives such a file, and it is a valid answer (N_p = 0). Repeated timestamps are an error unless
    `duplicates` is keep-first or keep-last (local evaluation of files such as TUM fr2_desk).
    Raises `InvalidTrajectoryFile(source, problem, line)` for any bad input.

    The fast reader reads well-formed files; anything it declines or finds invalid is read again
    by the reference reader, which defines the result and names the line of a problem.
    """
    f = as_format(fmt)
    policy = DuplicateStamps(duplicates)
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
    if data is not None:
        traj = parse_fast(data, f, times_ns=times_ns, duplicates=policy)
        if traj is not None:
            return traj
    return parse_reference(
        text if isinstance(text, str) else _decode(text, source),
        f,
        source=source,
        times_ns=times_ns,
        allow_empty=allow_empty,
        duplicates=policy,
    )


def read_trajectory(
    path: str | Path,
    fmt: TrajectoryFormat | str = "tum",
    *,
    times_ns: IntArray | None = None,
    allow_empty: bool = False,
    duplicates: DuplicateStamps | str = DuplicateStamps.ERROR,
) -> Trajectory:
    """Read a trajectory file; see `parse_trajectory`."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InvalidTrajectoryFile(path, f"cannot read: {exc.strerror or exc}") from None
    return parse_trajectory(
        data, fmt, source=str(path), times_ns=times_ns, allow_empty=allow_empty, duplicates=duplicates
    )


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
