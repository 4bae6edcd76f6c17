"""One data folder for every command (issue 11): `serve`, `db upgrade`, `user create`, `token create`,
`rescore` and `dataset load` default to `./drivebench-data`, take `--data-dir`, and a command that
finds no migrated database says so in one line naming the command that creates it."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import build_parser
from app.core.datadir import DEFAULT_DATA_DIR
from app.core.settings import Settings
from tests.service_helpers import write_tiny_benchmark

CLI = [sys.executable, "-m", "app.cli"]
PASSWORD = "correct-horse-battery"


def run(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """The real `drivebench` in a shell that sets none of the service's variables."""
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "BROKER_URL", "DATA_DIR")}
    return subprocess.run([*CLI, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


def test_every_database_command_defaults_to_serves_folder() -> None:
    parser = build_parser()
    serve = parser.parse_args(["serve"])
    assert Path(serve.data_dir) == DEFAULT_DATA_DIR == Path("drivebench-data")
    assert Settings.model_fields["data_dir"].default == DEFAULT_DATA_DIR
    for argv in (
        ["db", "upgrade"],
        ["user", "create", "a", "--email", "a@b.c", "--password", PASSWORD],
        ["token", "create", "a"],
        ["rescore", "--all"],
        ["dataset", "load", "bench"],
    ):
        args = parser.parse_args([*argv, "--data-dir", "elsewhere"])
        assert args.data_dir == Path("elsewhere"), argv


@pytest.mark.parametrize(
    "argv",
    [
        ["user", "create", "alice", "--email", "alice@example.org", "--password", PASSWORD],
        ["token", "create", "alice"],
        ["rescore", "--all"],
    ],
)
def test_no_database_is_one_line_naming_db_upgrade(tmp_path: Path, argv: list[str]) -> None:
    done = run(tmp_path, *argv)
    expected_db = tmp_path / "drivebench-data" / "drivebench.db"
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.count("\n") == 1
    assert done.stderr.startswith(
        f"error: no database at {expected_db}: create it with `drivebench db upgrade`"
    )
    assert not expected_db.exists()  # looking did not create an empty file
    done = run(tmp_path, *argv, "--data-dir", "other")
    assert done.returncode == 2 and "`drivebench db upgrade --data-dir other`" in done.stderr


def test_an_unmigrated_database_is_named_too(tmp_path: Path) -> None:
    folder = tmp_path / "drivebench-data"
    folder.mkdir()
    sqlite3.connect(folder / "drivebench.db").close()  # an empty SQLite file: no tables
    done = run(tmp_path, "token", "create", "alice")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert "has no tables (not migrated)" in done.stderr and "`drivebench db upgrade`" in done.stderr


def test_upgrade_then_accounts_go_into_the_same_default_database(tmp_path: Path) -> None:
    assert run(tmp_path, "db", "upgrade").returncode == 0
    assert (tmp_path / "drivebench-data" / "drivebench.db").is_file()
    done = run(tmp_path, "user", "create", "alice", "--email", "alice@example.org", "--password", PASSWORD)
    assert done.returncode == 0, done.stderr
    done = run(tmp_path, "token", "create", "alice")
    assert done.returncode == 0 and done.stdout.strip().splitlines()[-1].startswith("dbk_")
    bench = write_tiny_benchmark(tmp_path / "bench")
    assert run(tmp_path, "dataset", "load", str(bench)).returncode == 0
    with sqlite3.connect(tmp_path / "drivebench-data" / "drivebench.db") as conn:
        assert conn.execute("select name from users").fetchall() == [("alice",)]
    # another folder is another database, named explicitly
    assert run(tmp_path, "db", "upgrade", "--data-dir", "second").returncode == 0
    done = run(tmp_path, "token", "create", "alice", "--data-dir", "second")
    assert (done.returncode == 2 and "no user" in done.stderr.lower()) or "alice" in done.stderr
