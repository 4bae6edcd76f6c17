"""Session names and the file names that stand for them in submission archives (DESIGN §3.2, §6).

A session is named `<location>/<YYYY-MM-DD_hh-mm-ss>` (the local start time, as in the paper). In a
submission archive each session is one member `<session>.txt` with `/` replaced by `__`, e.g.
`B2_F1/2018-09-21_14-46-46` ↔ `B2_F1__2018-09-21_14-46-46.txt`. Location names never contain `__`
(the schema enforces it), so the mapping is a bijection.
"""

from __future__ import annotations

import re
from datetime import datetime

LOCATION_PATTERN = r"[A-Za-z0-9](?:[A-Za-z0-9]|_(?!_))*"
"""Letters, digits and single underscores (no `__`, which is the archive separator)."""

STAMP_FORMAT = "%Y-%m-%d_%H-%M-%S"
STAMP_PATTERN = r"\d{4}-\d{2}-\d{2}_\d{2}-\d{2}-\d{2}"
SESSION_RE = re.compile(rf"^(?P<location>{LOCATION_PATTERN})/(?P<stamp>{STAMP_PATTERN})$")
LOCATION_RE = re.compile(rf"^{LOCATION_PATTERN}$")

ARCHIVE_SEPARATOR = "__"
ARCHIVE_SUFFIX = ".txt"


def session_name(location: str, start_time: datetime) -> str:
    """`<location>/<YYYY-MM-DD_hh-mm-ss>` from a location and a (naive, local) start time."""
    if not LOCATION_RE.match(location):
        raise ValueError(f"invalid location name {location!r}")
    return f"{location}/{start_time.strftime(STAMP_FORMAT)}"


def split_session_name(name: str) -> tuple[str, datetime]:
    """(location, start time) of a session name; ValueError when it is not of the paper's form."""
    match = SESSION_RE.match(name)
    if match is None:
        raise ValueError(f"session name {name!r} is not '<location>/<YYYY-MM-DD_hh-mm-ss>'")
    try:
        stamp = datetime.strptime(match["stamp"], STAMP_FORMAT)
    except ValueError as exc:
        raise ValueError(f"session name {name!r} has an impossible date/time: {exc}") from None
    return match["location"], stamp


def session_to_filename(name: str) -> str:
    """Archive member name of a session: `B2_F1/2018-09-21_14-46-46` → `B2_F1__2018-09-21_14-46-46.txt`."""
    split_session_name(name)
    return name.replace("/", ARCHIVE_SEPARATOR) + ARCHIVE_SUFFIX


def filename_to_session(fname: str) -> str:
    """Inverse of `session_to_filename`; ValueError naming the file when it is not a session file."""
    base = fname.rsplit("/", 1)[-1]
    if not base.endswith(ARCHIVE_SUFFIX):
        raise ValueError(f"{fname!r}: expected '<location>__<YYYY-MM-DD_hh-mm-ss>.txt'")
    stem = base[: -len(ARCHIVE_SUFFIX)]
    location, sep, stamp = stem.rpartition(ARCHIVE_SEPARATOR)
    if not sep:
        raise ValueError(f"{fname!r}: expected '<location>__<YYYY-MM-DD_hh-mm-ss>.txt'")
    name = f"{location}/{stamp}"
    try:
        split_session_name(name)
    except ValueError as exc:
        raise ValueError(f"{fname!r}: {exc}") from None
    return name


PAIR_ARROW = " → "


def pair_label(test_session: str, mapping_session: str | None) -> str:
    """How a session is named where it is scored: a place-recognition test session as the
    (mapping, test) pair it forms, `<mapping> → <test>`; any other session by its own name."""
    return f"{mapping_session}{PAIR_ARROW}{test_session}" if mapping_session else test_session
