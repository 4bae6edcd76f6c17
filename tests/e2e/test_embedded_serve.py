"""The embedded default end to end: `drivebench serve` as a real process tree on SQLite + kombu's
filesystem transport, driven only through HTTP and the `drivebench submit/status` client.

First start: demo benchmark generated and loaded, baselines scored and published, admin token
printed once. A submission made with that token is scored and ranked; a worker killed with SIGKILL
is restarted by the supervisor; SIGINT stops every process; a restart keeps all data and does not
regenerate anything; a supervisor killed with SIGKILL takes its children with it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.e2e.procs import ROOT, alive, descendants, free_port, wait_for

pytestmark = [pytest.mark.services, pytest.mark.timeout(420)]

CLI = [sys.executable, "-m", "app.cli"]


class Serve:
    """`drivebench serve` in its own session (SIGINT reaches only the supervisor, as Ctrl-C would
    reach it in a terminal whose children live in their own process groups)."""

    def __init__(self, data_dir: Path, port: int) -> None:
        self.port = port
        self.lines: list[str] = []
        self.popen = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--data-dir", str(data_dir)],
            cwd=data_dir.parent,
            env={k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "BROKER_URL", "DATA_DIR")},
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self.lines.append(line.rstrip("\n"))

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def output(self) -> str:
        return "\n".join(self.lines)

    def line_with(self, text: str, timeout_s: float) -> str:
        def find() -> str | None:
            if self.popen.poll() is not None:
                raise AssertionError(f"serve exited with {self.popen.returncode}:\n{self.output()}")
            return next((line for line in self.lines if text in line), None)

        return wait_for(find, timeout_s=timeout_s, what=f"serve to print {text!r}\n{self.output()}")

    def health(self) -> dict[str, Any]:
        body: dict[str, Any] = httpx.get(f"{self.url}/api/v1/health", timeout=10).json()
        return body

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 60) -> int:
        self.popen.send_signal(sig)
        code = self.popen.wait(timeout=timeout_s)
        self._reader.join(timeout=10)
        return code

    def kill(self) -> None:
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait(timeout=10)


def _client_env(serve: Serve, token: str) -> dict[str, str]:
    return {**os.environ, "DRIVEBENCH_SERVER": serve.url, "DRIVEBENCH_TOKEN": token}


def _leaderboard(serve: Serve, track: str) -> list[dict[str, Any]]:
    entries: list[dict[str, Any]] = httpx.get(f"{serve.url}/api/v1/leaderboards/{track}", timeout=30).json()[
        "entries"
    ]
    return entries


def test_serve_scores_ranks_restarts_workers_stops_cleanly_and_keeps_data(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    port = free_port()
    serve = Serve(data_dir, port)
    try:
        token = serve.line_with("api token:", timeout_s=240).split("api token:")[1].strip()
        password_line = serve.line_with("password:", timeout_s=5)
        assert len(password_line.split("password:")[1].strip()) >= 16
        health = serve.health()
        assert (health["database"], health["broker"], health["workers"]) == ("ok", "ok", 1)

        # The generated baselines were scored and published through the same path as anyone's.
        baselines = wait_for(
            lambda: (entries := _leaderboard(serve, "odometry")) and len(entries) == 3 and entries,
            timeout_s=120,
            what="the three odometry baselines on the leaderboard",
        )
        assert {e["method_name"] for e in baselines} == {"wheel-odometry", "vio-drifting", "slam-loop-closed"}

        # A submission with the printed token, through the command-line client (REST underneath).
        archive = data_dir / "benchmark" / "baselines" / "odometry" / "wheel-odometry.zip"
        submit = subprocess.run(
            [*CLI, "submit", str(archive), "--track", "odometry", "--method", "e2e-wheel", "--wait"],
            env=_client_env(serve, token),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert submit.returncode == 0, submit.stdout + submit.stderr
        first_line = submit.stdout.splitlines()[0]
        submission_id = int(first_line.split()[1].rstrip(":"))
        assert f"submission {submission_id}: scored" in submit.stdout
        assert "t_err_pct" in submit.stdout  # the results table
        published = httpx.post(
            f"{serve.url}/api/v1/submissions/{submission_id}/publish",
            headers={"Authorization": f"Bearer {token}"},
            timeout=30,
        )
        assert published.status_code == 200, published.text
        entries = _leaderboard(serve, "odometry")
        by_name = {e["method_name"]: e for e in entries}
        mine, twin = by_name["e2e-wheel"], by_name["wheel-odometry"]
        # Same files as the wheel-odometry baseline: same numbers; the tie goes to the earlier entry.
        assert mine["metrics"] == twin["metrics"]
        assert mine["rank"] == twin["rank"] + 1
        assert [e["rank"] for e in entries] == [1, 2, 3, 4]

        # A worker that dies is restarted by the supervisor.
        tree = descendants(serve.popen.pid)
        worker_line = next(line for line in serve.lines if "started worker1 (pid" in line)
        worker_pid = int(worker_line.split("(pid ")[1].split(",")[0])
        os.kill(worker_pid, signal.SIGKILL)
        serve.line_with(f"worker1 (pid {worker_pid}) exited with code -9", timeout_s=30)
        wait_for(
            lambda: sum("started worker1 (pid" in line for line in serve.lines) == 2,
            timeout_s=30,
            what="worker1 to be restarted",
        )
        wait_for(lambda: serve.health()["workers"] == 1, timeout_s=60, what="the new worker to answer")

        # SIGINT (Ctrl-C) stops everything: no process of the tree survives.
        tree |= descendants(serve.popen.pid)
        assert serve.stop(signal.SIGINT) == 0
        assert "all processes stopped" in serve.output()
        wait_for(lambda: not any(alive(pid) for pid in tree), timeout_s=15, what="every child to exit")
    finally:
        serve.kill()

    # Restart: the data is kept, nothing is generated or created again.
    again = Serve(data_dir, port)
    try:
        again.line_with("drivebench is running at", timeout_s=120)
        output = again.output()
        for first_start_only in (
            "generating the demo benchmark",
            "loading the benchmark",
            "admin account created",
        ):
            assert first_start_only not in output
        assert "submitted baseline" not in output
        status = subprocess.run(
            [*CLI, "status", str(submission_id)],
            env=_client_env(again, token),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert status.returncode == 0, status.stderr
        assert f"submission {submission_id}: scored" in status.stdout
        assert [e["method_name"] for e in _leaderboard(again, "odometry")] == [
            e["method_name"] for e in entries
        ]
        tree = descendants(again.popen.pid)
        assert again.stop(signal.SIGTERM) == 0
        wait_for(lambda: not any(alive(pid) for pid in tree), timeout_s=15, what="every child to exit")
    finally:
        again.kill()

    # Even a supervisor killed with SIGKILL leaves no orphan: its children die with it (PDEATHSIG).
    third = Serve(data_dir, port)
    try:
        third.line_with("drivebench is running at", timeout_s=120)
        tree = descendants(third.popen.pid)
        assert len(tree) >= 4  # api, worker, its pool process, sweeper
        third.popen.send_signal(signal.SIGKILL)
        third.popen.wait(timeout=10)
        wait_for(lambda: not any(alive(pid) for pid in tree), timeout_s=30, what="orphans to exit")
    finally:
        third.kill()
