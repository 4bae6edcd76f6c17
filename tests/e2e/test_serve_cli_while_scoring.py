"""`drivebench user create` and `token create` beside a `drivebench serve` that is scoring
(issue 8 §5): scoring holds SQLite's write lock only for its short claim and write transactions,
and every CLI writer takes the lock first and waits the busy timeout, so each command succeeds
(before, a command run while a submission was scored failed with `database is locked` and a
traceback)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.e2e.procs import ROOT, free_port
from tests.e2e.stack import submit, wait_terminal
from tests.e2e.test_embedded_serve import Serve

pytestmark = [pytest.mark.services, pytest.mark.timeout(600)]

CLI = [sys.executable, "-m", "app.cli"]


def _cli(data_dir: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "BROKER_URL")}
    env["DATA_DIR"] = str(data_dir)
    return subprocess.run(
        [*CLI, *args], env=env, cwd=ROOT, capture_output=True, text=True, timeout=120, check=False
    )


def test_user_and_token_create_succeed_while_serve_scores_submissions(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    serve = Serve(data_dir, free_port())
    try:
        token = serve.line_with("api token:", timeout_s=300).split("api token:")[1].strip()
        serve.line_with("drivebench is running at", timeout_s=120)
        baselines = data_dir / "benchmark" / "baselines"
        archives = sorted(baselines.glob("odometry/*.zip"))  # TUM files, as `submit` declares
        assert len(archives) >= 3, archives
        ids = [
            int(submit(serve.url, token, path.read_bytes(), track=path.parent.name, method=f"m{i}")["id"])
            for i, path in enumerate(archives)
        ]

        results = []
        for i in range(4):
            results.append(
                _cli(
                    data_dir,
                    "user",
                    "create",
                    f"user{i}",
                    "--email",
                    f"u{i}@example.org",
                    "--password",
                    "pw-123456789",
                )
            )
            results.append(_cli(data_dir, "token", "create", f"user{i}", "--token-name", f"t{i}"))
        for result in results:
            assert result.returncode == 0, result.stdout + result.stderr
            assert "Traceback" not in result.stderr and "database is locked" not in result.stderr
        assert sum("shown only now" in r.stdout for r in results) == 4

        final = wait_terminal(serve.url, token, ids, timeout_s=300)
        assert {body["status"] for body in final.values()} == {"scored"}, final
    finally:
        serve.kill()
