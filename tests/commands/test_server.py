"""`drivebench serve | api | worker | sweeper | submit | status`: arguments, process command lines, errors."""

from __future__ import annotations

import argparse
import fcntl
import socket
import sys
from pathlib import Path

import pytest

from app.cli import build_parser, main
from app.commands import server


def _parse(*argv: str) -> argparse.Namespace:
    return build_parser().parse_args(list(argv))


def test_serve_defaults_match_the_documented_contract() -> None:
    args = _parse("serve")
    assert (args.host, args.port, args.data_dir, args.workers) == ("127.0.0.1", 8000, "drivebench-data", 1)
    assert args.handler is server.run_serve
    args = _parse("serve", "--host", "0.0.0.0", "--port", "9000", "--data-dir", "/srv/db", "--workers", "3")
    assert (args.host, args.port, args.data_dir, args.workers) == ("0.0.0.0", 9000, "/srv/db", 3)


def test_worker_runs_celery_with_this_interpreter_and_the_worker_app() -> None:
    argv = server.celery_worker_argv(_parse("worker", "--concurrency", "4", "--hostname", "w1@%h"))
    assert argv[:6] == [sys.executable, "-m", "celery", "-A", "worker.celery_app", "worker"]
    assert argv[argv.index("--concurrency") + 1] == "4"
    assert argv[argv.index("--hostname") + 1] == "w1@%h"
    assert {"--without-gossip", "--without-mingle"} <= set(argv)
    assert "--without-heartbeat" not in argv  # Flower needs the event heartbeats
    default = server.celery_worker_argv(_parse("worker"))
    assert "--hostname" not in default and default[default.index("--concurrency") + 1] == "1"


def test_sweeper_runs_the_loop_or_celery_beat() -> None:
    loop = server.sweeper_loop_argv(_parse("sweeper", "--interval", "7.5", "--once"))
    assert loop == [sys.executable, "-m", "worker.sweeper", "--interval", "7.5", "--once"]
    beat = server.celery_beat_argv(_parse("sweeper", "--beat", "--schedule", "/tmp/s"))
    assert beat[:6] == [sys.executable, "-m", "celery", "-A", "worker.celery_app", "beat"]
    assert beat[beat.index("--schedule") + 1] == "/tmp/s"


def test_api_and_client_commands_are_registered() -> None:
    assert _parse("api").handler is server.run_api
    args = _parse("submit", "run.zip", "--track", "odometry", "--method", "VIO", "--wait")
    assert (args.archive, args.track, args.method, args.format, args.wait) == (
        "run.zip",
        "odometry",
        "VIO",
        "tum",
        True,
    )
    assert _parse("status", "12").id == 12
    with pytest.raises(SystemExit):
        _parse("submit", "run.zip", "--track", "odometry", "--method", "VIO", "--format", "ply")


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
    return port


def test_submit_to_an_unreachable_server_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    archive = tmp_path / "run.zip"
    archive.write_bytes(b"PK\x05\x06" + b"\x00" * 18)
    monkeypatch.delenv("DRIVEBENCH_TOKEN", raising=False)
    url = f"http://127.0.0.1:{_closed_port()}"
    code = main(
        ["submit", str(archive), "--track", "odometry", "--method", "m", "--server", url, "--token", "t"]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"error: cannot reach the server at {url}") and err.count("\n") == 1
    code = main(["submit", str(archive), "--track", "odometry", "--method", "m", "--server", url])
    assert code == 2
    assert "submitting needs an API token: pass --token or set DRIVEBENCH_TOKEN" in capsys.readouterr().err


def test_serve_refuses_a_taken_port_a_busy_data_dir_and_zero_workers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        code = main(["serve", "--port", str(port), "--data-dir", str(tmp_path / "a")])
    assert code == 2
    assert f"--port {port}: cannot listen on 127.0.0.1:{port}" in capsys.readouterr().err

    busy = tmp_path / "b"
    busy.mkdir()
    with (busy / "serve.lock").open("a") as lock:
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        code = main(["serve", "--port", str(_closed_port()), "--data-dir", str(busy)])
    assert code == 2
    assert "another `drivebench serve` is using this data directory" in capsys.readouterr().err

    assert main(["serve", "--workers", "0", "--data-dir", str(tmp_path / "c")]) == 2
    assert "--workers 0: need at least one worker" in capsys.readouterr().err
