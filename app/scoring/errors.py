"""One root exception for the scorer, one subclass per kind of problem.

Every message names what a person must fix: the file and line for a bad input file, the session or
option otherwise. The CLI prints `error: <message>` and exits 2; the worker marks the submission
`rejected` with the same message.
"""

from __future__ import annotations

from pathlib import Path


class ScoringError(Exception):
    """Root of every expected scorer failure (bad input, not a bug)."""


class InvalidTrajectoryFile(ScoringError):
    """A trajectory or localization file that cannot be read; names file, line and problem."""

    def __init__(self, path: str | Path, problem: str, line: int | None = None) -> None:
        self.path = str(path)
        self.line = line
        self.problem = problem
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {problem}")


class AssociationError(ScoringError):
    """Estimate and reference share no (or too few) poses within the association window."""


class AlignmentError(ScoringError):
    """The alignment is undefined for the matched poses (too few, collinear, zero spread)."""


class MetricError(ScoringError):
    """A metric cannot be computed with the given options (e.g. no RPE pair for the chosen delta)."""


class PlaceRecognitionError(ScoringError):
    """Localizations or reference unusable for the place-recognition evaluation."""
