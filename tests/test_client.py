"""The API client's own logic: configuration, error decoding, polling and the results table.

The client against a real server is covered end to end in tests/e2e/.
"""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from app.client import (
    ApiError,
    ClientConfig,
    DrivebenchClient,
    _api_error,
    exit_code_for,
    flatten_scalars,
    format_status,
)
from app.core.errors import UserError


def test_command_line_values_win_over_the_environment() -> None:
    env = {"DRIVEBENCH_SERVER": "http://env:9000/", "DRIVEBENCH_TOKEN": "env-token"}
    assert ClientConfig.resolve(None, None, env) == ClientConfig("http://env:9000", "env-token")
    assert ClientConfig.resolve("https://cli", "cli-token", env) == ClientConfig("https://cli", "cli-token")
    assert ClientConfig.resolve(None, None, {}) == ClientConfig("http://127.0.0.1:8000", None)
    with pytest.raises(UserError, match="expected an http:// or https:// URL"):
        ClientConfig.resolve("ftp://x", None, {})


def test_api_errors_carry_code_detail_and_retry_after() -> None:
    response = httpx.Response(
        429,
        headers={"Retry-After": "120"},
        json={"error": "quota_exceeded", "detail": "3 submissions per day on track odometry"},
    )
    error = _api_error(response)
    assert (error.status_code, error.code, error.retry_after_s) == (429, "quota_exceeded", 120.0)
    assert str(error) == (
        "server refused the request (429 quota_exceeded): 3 submissions per day on track odometry; "
        "retry after 120 s"
    )
    plain = _api_error(httpx.Response(502, text="<html>bad gateway</html>"))
    assert (plain.code, plain.detail, plain.retry_after_s) == ("http_error", "Bad Gateway", None)


def test_wait_polls_until_a_terminal_state(tmp_path: Path) -> None:
    states = iter(["queued", "running", "running", "scored"])
    seen: list[str] = []

    def handler(request: httpx.Request) -> httpx.Response:
        assert request.headers["Authorization"] == "Bearer t0k"
        return httpx.Response(200, json={"id": 7, "status": next(states)})

    sleeps: list[float] = []
    client = DrivebenchClient(ClientConfig("http://server", "t0k"), transport=httpx.MockTransport(handler))
    with client:
        body = client.wait(7, poll_s=0.5, on_change=seen.append, sleep=sleeps.append, clock=lambda: 0.0)
    assert body["status"] == "scored"
    assert seen == ["queued", "running", "scored"]
    assert sleeps == [0.5, 0.5, 0.5]


def test_wait_gives_up_after_its_timeout() -> None:
    clock = iter([0.0, 0.0, 5.0, 11.0])
    transport = httpx.MockTransport(lambda _r: httpx.Response(200, json={"id": 1, "status": "running"}))
    with (
        DrivebenchClient(ClientConfig("http://server", None), transport=transport) as client,
        pytest.raises(UserError, match=r"submission 1 is still 'running' after 10 s"),
    ):
        client.wait(1, timeout_s=10, sleep=lambda _s: None, clock=lambda: next(clock))


def test_unreachable_server_is_a_user_error() -> None:
    def refuse(request: httpx.Request) -> httpx.Response:
        raise httpx.ConnectError("connection refused", request=request)

    with (
        DrivebenchClient(ClientConfig("http://server", "t"), transport=httpx.MockTransport(refuse)) as client,
        pytest.raises(UserError, match="cannot reach the server at http://server"),
    ):
        client.status(3)


def test_submit_streams_the_archive_as_multipart(tmp_path: Path) -> None:
    archive = tmp_path / "run.zip"
    archive.write_bytes(b"PK\x05\x06" + b"\x00" * 18)
    captured: dict[str, bytes] = {}

    def handler(request: httpx.Request) -> httpx.Response:
        captured["body"] = request.read()
        captured["type"] = request.headers["Content-Type"].encode()
        return httpx.Response(202, json={"id": 5, "status": "queued", "url": "/api/v1/submissions/5"})

    client = DrivebenchClient(ClientConfig("http://server", "t"), transport=httpx.MockTransport(handler))
    with client:
        body = client.submit(
            archive, track="odometry", method_name="VIO", fmt="tum", metadata={"setting": "mono"}
        )
    assert body == {"id": 5, "status": "queued", "url": "/api/v1/submissions/5"}
    assert captured["type"].startswith(b"multipart/form-data; boundary=")
    for part in (
        b'name="track"\r\n\r\nodometry',
        b'name="method_name"\r\n\r\nVIO',
        b'name="setting"\r\n\r\nmono',
    ):
        assert part in captured["body"]
    assert b'filename="run.zip"' in captured["body"] and b"PK\x05\x06" in captured["body"]
    with (
        pytest.raises(UserError, match="needs an API token"),
        DrivebenchClient(ClientConfig("http://s", None)) as c,
    ):
        c.submit(archive, track="odometry", method_name="VIO")
    with pytest.raises(UserError, match="no such file"), DrivebenchClient(ClientConfig("http://s", "t")) as c:
        c.submit(tmp_path / "missing.zip", track="odometry", method_name="VIO")


def test_flatten_keeps_scalars_and_drops_series() -> None:
    nested = {"ate": {"trans": {"rmse": 0.5, "n": 10}}, "weights": [1.0, 0.0], "ok": True, "s_prf": None}
    assert flatten_scalars(nested) == {"ate.trans.rmse": 0.5, "ate.trans.n": 10, "ok": True, "s_prf": None}


def test_status_table_shows_preferred_metrics_first() -> None:
    body = {
        "id": 12,
        "status": "scored",
        "error": None,
        "track": "odometry",
        "method_name": "VIO",
        "results": {
            "aggregate": {"drift": {"t_err_pct": 1.23456}, "complete": True},
            "sessions": {
                "B2_F1/2019-01-01_10-00-00": {"coverage": 1.0, "ate": {"trans": {"rmse": 0.25}}, "zz": 3},
                "B6_B1/2019-02-01_10-00-00": {"coverage": 0.5, "ate": {"trans": {"rmse": 1.5}}, "zz": 4},
            },
        },
    }
    text = format_status(body)
    assert text.splitlines() == [
        "submission 12: scored  (track odometry, method VIO)",
        "",
        "session                    ate.trans.rmse  coverage  zz",
        "-------------------------  --------------  --------  --",
        "B2_F1/2019-01-01_10-00-00            0.25         1   3",
        "B6_B1/2019-02-01_10-00-00             1.5       0.5   4",
        "",
        "aggregate        value",
        "---------------  -----",
        "drift.t_err_pct  1.235",
        "complete           yes",
    ]
    rejected = format_status({"id": 3, "status": "rejected", "error": "B2_F1.txt line 4: 7 columns"})
    assert rejected.splitlines()[1] == "error: B2_F1.txt line 4: 7 columns"
    json.dumps(body)  # the table is built from JSON-safe data only


def test_exit_codes_distinguish_rejected_from_failed() -> None:
    assert [exit_code_for(s) for s in ("scored", "queued", "rejected", "failed", "withdrawn")] == [
        0,
        0,
        2,
        1,
        1,
    ]
    assert isinstance(ApiError(400, "x", "y"), UserError)
