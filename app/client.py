"""HTTP client of the REST API (DESIGN.md §9): what `drivebench submit` and `drivebench status` run.

The client talks to a server only over HTTP, so it works against `drivebench serve` on this machine
and against a production deployment alike. The server URL and token come from the command line or
from the environment (`DRIVEBENCH_SERVER`, `DRIVEBENCH_TOKEN`).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

from app.benchmarks.metrics import result_table_paths
from app.core.errors import UserError

DEFAULT_SERVER = "http://127.0.0.1:8000"
SERVER_ENV = "DRIVEBENCH_SERVER"
TOKEN_ENV = "DRIVEBENCH_TOKEN"

#: Submission states after which nothing changes any more without a person acting (DESIGN.md §6).
TERMINAL_STATES = frozenset({"scored", "rejected", "failed", "cancelled", "withdrawn"})

#: Metrics shown first in a results table when a result holds them (dotted paths into the
#: flattened result dicts): the registry's board columns, then the number of matched poses;
#: anything else scalar follows, so no number is hidden.
PREFERRED_COLUMNS = (*result_table_paths(), "matched")


class ApiError(UserError):
    """The server answered with a 4xx/5xx JSON error (`{"error": code, "detail": text}`)."""

    def __init__(self, status_code: int, code: str, detail: str, retry_after_s: float | None = None):
        self.status_code = status_code
        self.code = code
        self.detail = detail
        self.retry_after_s = retry_after_s
        message = f"server refused the request ({status_code} {code}): {detail}"
        if retry_after_s is not None:
            message += f"; retry after {retry_after_s:g} s"
        super().__init__(message)


@dataclass(frozen=True)
class ClientConfig:
    """Where the server is and who we are; `token` may be None for public endpoints."""

    server: str
    token: str | None
    timeout_s: float = 60.0

    @classmethod
    def resolve(
        cls, server: str | None, token: str | None, environ: Mapping[str, str] | None = None
    ) -> ClientConfig:
        """Command-line values win over `DRIVEBENCH_SERVER` / `DRIVEBENCH_TOKEN`; the server defaults
        to the embedded default address."""
        env = os.environ if environ is None else environ
        resolved_server = (server or env.get(SERVER_ENV) or DEFAULT_SERVER).rstrip("/")
        if not resolved_server.startswith(("http://", "https://")):
            raise UserError(f"--server {resolved_server!r}: expected an http:// or https:// URL")
        return cls(server=resolved_server, token=token or env.get(TOKEN_ENV) or None)


class DrivebenchClient:
    """A thin, synchronous client of `/api/v1`. Use as a context manager (it owns an httpx client)."""

    def __init__(self, config: ClientConfig, *, transport: httpx.BaseTransport | None = None):
        headers = {"Accept": "application/json"}
        if config.token:
            headers["Authorization"] = f"Bearer {config.token}"
        self.config = config
        self._http = httpx.Client(
            base_url=config.server, headers=headers, timeout=config.timeout_s, transport=transport
        )

    def __enter__(self) -> DrivebenchClient:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._http.close()

    def _request(self, method: str, path: str, **kwargs: Any) -> Any:
        try:
            response = self._http.request(method, path, **kwargs)
        except httpx.TransportError as exc:
            raise UserError(f"cannot reach the server at {self.config.server}: {exc}") from exc
        if response.status_code >= 400:
            raise _api_error(response)
        try:
            return response.json()
        except ValueError as exc:
            raise UserError(
                f"{method} {self.config.server}{path}: the server answered {response.status_code} "
                "with a body that is not JSON"
            ) from exc

    def submit(
        self,
        archive: Path,
        *,
        track: str,
        method_name: str,
        fmt: str = "tum",
        metadata: Mapping[str, str] | None = None,
    ) -> dict[str, Any]:
        """Upload `archive` (a zip, or a single trajectory file for a one-session track).

        Returns the server's 202 body `{"id", "status", "url"}`. The file is streamed, not read
        into memory at once.
        """
        if not archive.is_file():
            raise UserError(f"{archive}: no such file")
        if not self.config.token:
            raise UserError(f"submitting needs an API token: pass --token or set {TOKEN_ENV}")
        data = {"track": track, "method_name": method_name, "format": fmt, **(metadata or {})}
        content_type = "application/zip" if archive.suffix.lower() == ".zip" else "text/plain"
        with archive.open("rb") as handle:
            body: dict[str, Any] = self._request(
                "POST",
                "/api/v1/submissions",
                data=data,
                files={"file": (archive.name, handle, content_type)},
            )
        return body

    def status(self, submission_id: int) -> dict[str, Any]:
        """`GET /api/v1/submissions/{id}`: status, error and (once scored) results."""
        body: dict[str, Any] = self._request("GET", f"/api/v1/submissions/{submission_id}")
        return body

    def publish(self, submission_id: int) -> dict[str, Any]:
        """`POST /api/v1/submissions/{id}/publish` (owner or admin; the submission must be scored)."""
        body: dict[str, Any] = self._request("POST", f"/api/v1/submissions/{submission_id}/publish")
        return body

    def unpublish(self, submission_id: int) -> dict[str, Any]:
        """`POST /api/v1/submissions/{id}/unpublish` (owner or admin): off the leaderboard."""
        body: dict[str, Any] = self._request("POST", f"/api/v1/submissions/{submission_id}/unpublish")
        return body

    def withdraw(self, submission_id: int) -> dict[str, Any]:
        """`POST /api/v1/submissions/{id}/withdraw` (owner or admin): gone from every board, for good."""
        body: dict[str, Any] = self._request("POST", f"/api/v1/submissions/{submission_id}/withdraw")
        return body

    def my_submissions(self, track: str | None = None) -> list[dict[str, Any]]:
        """`GET /api/v1/submissions`: the token owner's submissions (newest first)."""
        params = {"track": track} if track else None
        body: list[dict[str, Any]] = self._request("GET", "/api/v1/submissions", params=params)
        return body

    def quota(self, track: str) -> dict[str, Any]:
        """`GET /api/v1/tracks/{track}/quota`: what is left of the token owner's quota on a track."""
        body: dict[str, Any] = self._request("GET", f"/api/v1/tracks/{track}/quota")
        return body

    def benchmark(self) -> dict[str, Any]:
        """`GET /api/v1/benchmark`: the public facts (locations, sessions, tracks, rules)."""
        body: dict[str, Any] = self._request("GET", "/api/v1/benchmark")
        return body

    def methods(self) -> list[dict[str, Any]]:
        """`GET /api/v1/methods`: the token owner's methods."""
        body: list[dict[str, Any]] = self._request("GET", "/api/v1/methods")
        return body

    def update_method(self, method_id: int, changes: Mapping[str, Any]) -> dict[str, Any]:
        """`PATCH /api/v1/methods/{id}` with the fields to change (the owner only)."""
        body: dict[str, Any] = self._request("PATCH", f"/api/v1/methods/{method_id}", json=dict(changes))
        return body

    def health(self) -> dict[str, Any]:
        body: dict[str, Any] = self._request("GET", "/api/v1/health")
        return body

    def wait(
        self,
        submission_id: int,
        *,
        timeout_s: float = 600.0,
        poll_s: float = 1.0,
        on_change: Callable[[str], None] | None = None,
        sleep: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.monotonic,
    ) -> dict[str, Any]:
        """Poll until the submission reaches a terminal state; raise UserError after `timeout_s`."""
        deadline = clock() + timeout_s
        last_status: str | None = None
        while True:
            body = self.status(submission_id)
            status = str(body.get("status"))
            if status != last_status and on_change is not None:
                on_change(status)
            last_status = status
            if status in TERMINAL_STATES:
                return body
            if clock() >= deadline:
                raise UserError(
                    f"submission {submission_id} is still {status!r} after {timeout_s:g} s; "
                    f"check later with `drivebench status {submission_id}`"
                )
            sleep(poll_s)


def _api_error(response: httpx.Response) -> ApiError:
    code, detail = "http_error", response.reason_phrase or "request failed"
    try:
        body = response.json()
    except ValueError:
        body = None
    if isinstance(body, dict):
        code = str(body.get("error", code))
        raw_detail = body.get("detail", detail)
        detail = raw_detail if isinstance(raw_detail, str) else repr(raw_detail)
    retry_after: float | None = None
    header = response.headers.get("Retry-After")
    if header is not None:
        try:
            retry_after = float(header)
        except ValueError:
            retry_after = None
    return ApiError(response.status_code, code, detail, retry_after)


def flatten_scalars(value: Any, prefix: str = "") -> dict[str, float | int | str | None]:
    """Nested result dict → {"dotted.path": scalar}; lists (per-pose series, weights) are left out."""
    flat: dict[str, float | int | str | None] = {}
    if isinstance(value, Mapping):
        for key, item in value.items():
            path = f"{prefix}.{key}" if prefix else str(key)
            flat.update(flatten_scalars(item, path))
    elif (value is None or isinstance(value, bool | int | float | str)) and prefix:
        flat[prefix] = value
    return flat


def _format_cell(value: float | int | str | None) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return f"{value:.4g}"
    return str(value)


def _choose_columns(rows: list[dict[str, float | int | str | None]], limit: int = 8) -> list[str]:
    present: list[str] = []
    for row in rows:
        for key, value in row.items():
            if key not in present and not isinstance(value, str):
                present.append(key)
    preferred = [key for key in PREFERRED_COLUMNS if key in present]
    rest = [key for key in present if key not in preferred]
    return (preferred + rest)[:limit]


def render_table(headers: list[str], rows: list[list[str]]) -> str:
    """Plain-text table with left-aligned first column and right-aligned numbers."""
    widths = [len(h) for h in headers]
    for row in rows:
        widths = [max(w, len(cell)) for w, cell in zip(widths, row, strict=True)]

    def line(cells: list[str]) -> str:
        first = cells[0].ljust(widths[0])
        others = [cell.rjust(width) for cell, width in zip(cells[1:], widths[1:], strict=True)]
        return "  ".join([first, *others]).rstrip()

    separator = "  ".join("-" * w for w in widths)
    return "\n".join([line(headers), separator, *(line(r) for r in rows)])


def format_status(body: Mapping[str, Any]) -> str:
    """Human-readable status and, when there are results, a per-session table plus the aggregate."""
    lines = [
        f"submission {body.get('id')}: {body.get('status')}"
        f"  (track {body.get('track')}, method {body.get('method_name')})"
    ]
    if body.get("error"):
        lines.append(f"error: {body['error']}")
    results = body.get("results") or {}
    sessions = results.get("sessions") or {}
    if sessions:
        flat_rows = {name: flatten_scalars(result) for name, result in sessions.items()}
        columns = _choose_columns(list(flat_rows.values()))
        table_rows = [
            [name, *(_format_cell(flat.get(col)) for col in columns)] for name, flat in flat_rows.items()
        ]
        lines.append("")
        lines.append(render_table(["session", *columns], table_rows))
    aggregate = flatten_scalars(results.get("aggregate") or {})
    if aggregate:
        lines.append("")
        lines.append(
            render_table(["aggregate", "value"], [[k, _format_cell(v)] for k, v in aggregate.items()])
        )
    return "\n".join(lines)


def exit_code_for(status: str) -> int:
    """0 scored (or still in progress without --wait), 2 rejected (bad input), 1 any other end state."""
    if status == "rejected":
        return 2
    if status in TERMINAL_STATES and status != "scored":
        return 1
    return 0


def require_token(config: ClientConfig, what: str) -> None:
    """A `UserError` saying that `what` needs an API token, when the config has none."""
    if not config.token:
        raise UserError(
            f"{what} needs an API token: pass --token or set {TOKEN_ENV} "
            "(`drivebench token create NAME` prints one)"
        )


def _when(value: Any) -> str:
    """An ISO timestamp from the API, shortened to minutes (UTC); '-' for none."""
    if not value:
        return "-"
    text = str(value).replace("T", " ")
    return text[:16]


def format_submissions(rows: Sequence[Mapping[str, Any]], quotas: Mapping[str, Mapping[str, Any]]) -> str:
    """`drivebench submissions`: my submissions, then the remaining quota per track."""
    lines: list[str] = []
    if rows:
        table = [
            [
                str(row.get("id")),
                str(row.get("track")),
                str(row.get("method_name")),
                str(row.get("status")),
                "yes" if row.get("published") else "no",
                _format_cell(row.get("rank_value")),
                _when(row.get("created_at")),
            ]
            for row in rows
        ]
        headers = ["id", "track", "method", "status", "published", "rank value", "created (UTC)"]
        lines.append(render_table(headers, table))
    else:
        lines.append("no submissions yet")
    if quotas:
        quota_rows = [
            [
                track,
                _format_cell(q.get("remaining_day")),
                _format_cell(q.get("remaining_month")),
                _format_cell(q.get("remaining_rejected_day")),
                _when(q.get("next_allowed_at")),
            ]
            for track, q in quotas.items()
        ]
        lines.append("")
        lines.append("remaining quota ('-': no limit)")
        lines.append(
            render_table(["track", "today", "this month", "rejected today", "next allowed (UTC)"], quota_rows)
        )
    return "\n".join(lines)


def format_methods(methods: Sequence[Mapping[str, Any]]) -> str:
    """`drivebench methods`: my methods and their metadata."""
    if not methods:
        return "no methods yet (a method is created by its first submission)"
    rows = [
        [
            str(m.get("id")),
            str(m.get("name")),
            str(m.get("setting") or "-"),
            "yes" if m.get("monocular") else "no",
            _format_cell(m.get("runtime_s")),
            str(m.get("hardware") or "-"),
            str(m.get("paper_url") or "-"),
            str(m.get("code_url") or "-"),
        ]
        for m in methods
    ]
    headers = ["id", "name", "setting", "monocular", "runtime s", "hardware", "paper", "code"]
    return render_table(headers, rows)
