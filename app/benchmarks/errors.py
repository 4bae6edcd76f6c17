"""Errors raised while reading, generating, importing or exporting a benchmark.

All are `UserError`s: the CLI prints them as one `error:` line (exit 2) and the service shows the
message as it is. Every message names the file and, where it applies, the field or line.
"""

from __future__ import annotations

from app.core.errors import UserError


class BenchmarkError(UserError):
    """Root of every expected failure about a benchmark folder or its inputs."""


class InvalidBenchmarkFile(BenchmarkError):
    """A benchmark file (benchmark.yaml, calibration.yaml, a trajectory) is malformed.

    `path` is the file, `problem` what is wrong (it names the field path or line).
    """

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class MissingBenchmarkFile(BenchmarkError):
    """A file the benchmark definition requires is not on disk."""

    def __init__(self, path: str, why: str) -> None:
        self.path = path
        super().__init__(f"{path}: missing ({why})")


class UnknownSession(BenchmarkError):
    """A session name that the benchmark does not define."""


class UnknownTrack(BenchmarkError):
    """A track name that the benchmark does not define."""


class HiddenGroundTruth(BenchmarkError):
    """Ground truth was requested from a copy of the benchmark that does not hold it."""


class ImportFailed(BenchmarkError):
    """A raw DRIVE download cannot be imported (the message names the file and the problem)."""
