"""Format layouts, the parsed table and the problem type shared by the readers (DESIGN.md §4.1)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from app.scoring.errors import InvalidTrajectoryFile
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


class DuplicateStamps(StrEnum):
    """What a reader does with repeated timestamps: refuse (the server's rule) or keep one pose."""

    ERROR = "error"
    KEEP_FIRST = "keep-first"
    KEEP_LAST = "keep-last"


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


@dataclass(frozen=True)
class _Table:
    """Parsed rows before validation: time text (or exact times) and the (N, C) float columns."""

    time_tokens: list[str] | None
    values: FloatArray
    lines: IntArray | None  # 1-based file line of each row; None from the fast reader
    t_ns: IntArray | None = None  # exact times when the fast path already converted them


def as_format(fmt: TrajectoryFormat | str) -> TrajectoryFormat:
    try:
        return TrajectoryFormat(str(fmt).lower())
    except ValueError:
        choices = ", ".join(f.value for f in TrajectoryFormat)
        raise InvalidTrajectoryFile(
            "<format>", f"unknown trajectory format {fmt!r} (one of {choices})"
        ) from None
