"""Service errors about the loaded benchmark; each carries its HTTP status and a stable code.

`app.benchmarks.errors` holds the errors of benchmark folders and files (the CLI's side); these are
the API's: a lookup of the hosted benchmark or one of its tracks that finds nothing.
"""

from __future__ import annotations

from app.core.errors import NotFound


class TrackNotFound(NotFound):
    code = "track_not_found"


class NoBenchmark(NotFound):
    code = "no_benchmark"
