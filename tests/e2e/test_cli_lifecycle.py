"""A researcher's path through the real CLI against one real `drivebench serve` (issue 11): accounts
and tokens made in a second shell land in the server's database (one default data folder), and a
submission goes through submit, submissions (with quota), publish, unpublish, methods (list, edit)
and withdraw; without a token, `status` and the lifecycle commands say that a token is needed."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.e2e.procs import free_port, wait_for
from tests.e2e.test_embedded_serve import Serve

pytestmark = [pytest.mark.services, pytest.mark.timeout(600)]

CLI = [sys.executable, "-m", "app.cli"]


class Shell:
    """A second terminal in the directory where `serve` was started (no DATA_DIR / DATABASE_URL)."""

    def __init__(self, cwd: Path, server: str) -> None:
        self.cwd = cwd
        self.env = {
            k: v
            for k, v in os.environ.items()
            if k not in ("DATABASE_URL", "BROKER_URL", "DATA_DIR", "DRIVEBENCH_TOKEN", "DRIVEBENCH_SERVER")
        }
        self.env["DRIVEBENCH_SERVER"] = server

    def run(self, *args: str, token: str | None = None) -> subprocess.CompletedProcess[str]:
        env = dict(self.env)
        if token is not None:
            env["DRIVEBENCH_TOKEN"] = token
        return subprocess.run(
            [*CLI, *args], cwd=self.cwd, env=env, capture_output=True, text=True, timeout=300, check=False
        )

    def ok(self, *args: str, token: str | None = None) -> str:
        done = self.run(*args, token=token)
        assert done.returncode == 0, f"{args}: {done.returncode}\n{done.stdout}\n{done.stderr}"
        assert "Traceback" not in done.stderr
        return done.stdout


def wait_idle(server: str, timeout_s: float = 400) -> None:
    """Until the first start's baselines are scored. Scoring holds SQLite's write lock today, so a
    command run beside it can meet `database is locked` (issue 8, item 5, fixed separately)."""

    def idle() -> bool:
        counts = httpx.get(f"{server}/api/v1/status", timeout=30).json()["submissions"]
        return counts.get("scored", 0) > 0 and not counts.get("queued") and not counts.get("running")

    wait_for(idle, timeout_s=timeout_s, what="the baselines to be scored", poll_s=1.0)


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Serve, Shell]]:
    """One `drivebench serve` for the module, started as the README says, with the default data dir
    (`./drivebench-data` of its working directory)."""
    root = tmp_path_factory.mktemp("researcher")
    serve = Serve(root / "drivebench-data", free_port())
    try:
        serve.line_with("api token:", timeout_s=400)
        wait_idle(serve.url)
        yield serve, Shell(root, serve.url)
    finally:
        serve.kill()


@pytest.fixture(scope="module")
def alice(served: tuple[Serve, Shell]) -> str:
    """A user made in a second shell with the default data dir, and her token."""
    _, shell = served
    out = shell.ok(
        "user", "create", "alice", "--email", "alice@example.org", "--password", "correct-horse-battery"
    )
    assert "created user alice <alice@example.org>" in out
    out = shell.ok("token", "create", "alice")
    return out.strip().splitlines()[-1]


def test_a_token_made_in_a_second_shell_is_the_servers(served: tuple[Serve, Shell], alice: str) -> None:
    serve, shell = served
    me = httpx.get(f"{serve.url}/api/v1/me", headers={"Authorization": f"Bearer {alice}"}, timeout=30)
    assert me.status_code == 200 and me.json()["name"] == "alice"
    # naming the folder explicitly is the same database
    out = shell.ok("token", "create", "alice", "--token-name", "explicit", "--data-dir", "drivebench-data")
    token = out.strip().splitlines()[-1]
    assert httpx.get(
        f"{serve.url}/api/v1/me", headers={"Authorization": f"Bearer {token}"}, timeout=30
    ).is_success


def _submission_id(out: str) -> int:
    first = out.splitlines()[0]  # "submission 7: queued  http://..."
    assert first.startswith("submission "), out
    return int(first.split()[1].rstrip(":"))


def test_the_whole_lifecycle_from_the_cli(served: tuple[Serve, Shell], alice: str) -> None:
    serve, shell = served
    archive = shell.cwd / "drivebench-data" / "benchmark" / "baselines" / "odometry" / "wheel-odometry.zip"
    assert archive.is_file()
    out = shell.ok(
        "submit",
        str(archive),
        "--track",
        "odometry",
        "--method",
        "alice-vio",
        "--wait",
        "--timeout",
        "300",
        token=alice,
    )
    sid = _submission_id(out)
    assert "status: scored" in out

    mine = shell.ok("submissions", token=alice)
    row = next(line for line in mine.splitlines() if line.startswith(f"{sid} "))
    assert "odometry" in row and "alice-vio" in row and "scored" in row and " no " in f" {row} "
    assert "remaining quota" in mine
    quota_rows = mine.split("remaining quota", 1)[1]
    assert all(track in quota_rows for track in ("odometry", "mapping", "place-recognition"))

    assert "published" in shell.ok("publish", str(sid), token=alice)
    board = httpx.get(f"{serve.url}/api/v1/leaderboards/odometry", timeout=30).json()["entries"]
    assert sid in [entry["submission_id"] for entry in board]
    # published: visible without a token
    assert f"submission {sid}: scored" in shell.ok("status", str(sid))

    assert "not published" in shell.ok("unpublish", str(sid), token=alice)
    board = httpx.get(f"{serve.url}/api/v1/leaderboards/odometry", timeout=30).json()["entries"]
    assert sid not in [entry["submission_id"] for entry in board]

    methods = shell.ok("methods", token=alice)
    method_line = next(line for line in methods.splitlines() if "alice-vio" in line)
    method_id = method_line.split()[0]
    edited = shell.ok(
        "methods",
        "edit",
        method_id,
        "--setting",
        "mono+IMU",
        "--code-url",
        "https://example.org/vio",
        token=alice,
    )
    assert "updated: code_url, setting" in edited
    again = shell.ok("methods", "list", token=alice)
    assert "mono+IMU" in again and "https://example.org/vio" in again
    citation = shell.cwd / "alice-vio.bib"
    citation.write_text("@misc{alice2026, title = {alice-vio}}\n", encoding="utf-8")
    assert "updated: bibtex" in shell.ok("methods", "edit", method_id, "--bibtex", str(citation), token=alice)
    method = httpx.get(
        f"{serve.url}/api/v1/methods/{method_id}", headers={"Authorization": f"Bearer {alice}"}, timeout=30
    ).json()
    assert method["bibtex"] == "@misc{alice2026, title = {alice-vio}}"

    assert "withdrawn" in shell.ok("withdraw", str(sid), token=alice)
    mine = shell.ok("submissions", "--track", "odometry", token=alice)
    assert "withdrawn" in next(line for line in mine.splitlines() if line.startswith(f"{sid} "))


def test_without_a_token_the_cli_says_one_is_needed(served: tuple[Serve, Shell]) -> None:
    _, shell = served
    shell.ok("user", "create", "bob", "--email", "bob@example.org", "--password", "correct-horse-battery")
    bob = shell.ok("token", "create", "bob").strip().splitlines()[-1]
    archive = shell.cwd / "drivebench-data" / "benchmark" / "baselines" / "odometry" / "vio-drifting.zip"
    out = shell.ok("submit", str(archive), "--track", "odometry", "--method", "bob-private", token=bob)
    sid = _submission_id(out)
    for args in (("status", str(sid)), ("publish", str(sid)), ("submissions",), ("methods",)):
        done = shell.run(*args)
        assert done.returncode == 2, (args, done.stdout, done.stderr)
        assert done.stderr.startswith("error: ") and done.stderr.count("\n") == 1, done.stderr
        assert "token" in done.stderr and "DRIVEBENCH_TOKEN" in done.stderr
        assert "no submission" not in done.stderr
    # with the token the owner sees it
    assert f"submission {sid}:" in shell.ok("status", str(sid), token=bob)
