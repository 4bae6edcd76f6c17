"""The embedded supervisor with real child processes: restart on death, no orphan on stop."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

import pytest

from app.core.broker import filesystem_broker_dir, filesystem_transport_options
from app.core.errors import UserError
from app.embedded import (
    EmbeddedConfig,
    State,
    Supervisor,
    child_environment,
    find_baselines,
    prune_processed,
    secret_key,
)

# A child that starts a grandchild in its process group (as Celery's pool processes are), then sleeps.
PARENT_WITH_GRANDCHILD = (
    "import subprocess, sys, time\n"
    "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])\n"
    "print(child.pid, flush=True)\n"
    "time.sleep(600)\n"
)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); it has exited.
    try:
        with open(f"/proc/{pid}/stat", encoding="utf-8") as handle:
            return handle.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _wait_until(predicate: object, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return True
        time.sleep(0.05)
    return False


def test_stop_terminates_children_and_their_grandchildren(tmp_path: Path) -> None:
    lines: list[str] = []
    supervisor = Supervisor(dict(os.environ), lines.append)
    child = supervisor.add("parent", [sys.executable, "-c", PARENT_WITH_GRANDCHILD], tmp_path / "parent.log")
    assert _wait_until(lambda: (tmp_path / "parent.log").read_text().strip() != "")
    grandchild = int((tmp_path / "parent.log").read_text().split()[0])
    assert child.process is not None
    parent_pid = child.process.pid
    assert _alive(parent_pid) and _alive(grandchild)

    supervisor.stop(grace_s=5)

    assert not _alive(parent_pid)
    assert _wait_until(lambda: not _alive(grandchild), 5), "grandchild survived the supervisor"


def test_a_child_that_dies_is_restarted_with_a_new_pid(tmp_path: Path) -> None:
    lines: list[str] = []
    supervisor = Supervisor(dict(os.environ), lines.append)
    sleeper = [sys.executable, "-c", "import time; time.sleep(600)"]
    child = supervisor.add("sleeper", sleeper, tmp_path / "s.log")
    assert child.process is not None
    first_pid = child.process.pid
    os.kill(first_pid, signal.SIGKILL)
    assert _wait_until(lambda: child.process is not None and child.process.poll() is not None)
    exited = supervisor.poll()
    assert exited == [child]
    assert child.process is None and child.fast_exits == 1
    # First fast exit: restart after RESTART_BASE_S (1 s).
    supervisor.poll(now=child.next_start_at)
    try:
        assert child.process is not None and child.running
        assert child.process.pid != first_pid
        assert child.restarts == 1
        assert any("exited with code -9; restarting in 1 s" in line for line in lines)
    finally:
        supervisor.stop(grace_s=5)
    assert not child.running


def test_restart_backoff_doubles_on_consecutive_fast_exits(tmp_path: Path) -> None:
    supervisor = Supervisor(dict(os.environ), lambda _line: None)
    child = supervisor.add("crasher", [sys.executable, "-c", "raise SystemExit(3)"], tmp_path / "c.log")
    delays = []
    for _ in range(3):
        assert child.process is not None
        child.process.wait(timeout=10)
        now = time.monotonic()
        supervisor.poll(now=now)
        delays.append(round(child.next_start_at - now, 6))
        supervisor.poll(now=child.next_start_at)
    supervisor.stop(grace_s=1)
    assert delays == [1.0, 2.0, 4.0]
    assert child.fast_exits == 3


def test_filesystem_broker_url_maps_to_folders_under_it(tmp_path: Path) -> None:
    url = f"filesystem://localhost{tmp_path / 'broker'}"
    assert filesystem_broker_dir(url) == tmp_path / "broker"
    assert filesystem_broker_dir(f"filesystem://{tmp_path / 'broker'}") == tmp_path / "broker"
    assert filesystem_broker_dir("redis://127.0.0.1:6379/0") is None
    assert filesystem_transport_options("redis://127.0.0.1:6379/0") is None
    options = filesystem_transport_options(url)
    assert options is not None
    assert options["data_folder_in"] == options["data_folder_out"] == str(tmp_path / "broker" / "queue")
    assert options["control_folder"] == str(tmp_path / "broker" / "control")
    assert options["store_processed"] is True
    assert options["processed_folder"] == str(tmp_path / "broker" / "processed")
    assert all(Path(options[k]).is_dir() for k in ("data_folder_in", "control_folder", "processed_folder"))
    with pytest.raises(UserError, match="needs a folder"):
        filesystem_broker_dir("filesystem://")


def test_child_environment_points_every_process_at_the_data_dir(tmp_path: Path) -> None:
    config = EmbeddedConfig(data_dir=tmp_path)
    env = child_environment(config, base={"PATH": "/usr/bin", "ENVIRONMENT": "test"})
    assert env["DATABASE_URL"] == f"sqlite:///{tmp_path}/drivebench.db"
    assert env["BROKER_URL"] == f"filesystem://localhost{tmp_path}/broker"
    assert env["DATA_DIR"] == str(tmp_path)
    assert env["ENVIRONMENT"] == "test"  # an explicit choice is kept
    assert len(env["SECRET_KEY"]) >= 32
    # The key is created once and kept: sessions survive a restart.
    assert secret_key(tmp_path) == env["SECRET_KEY"]
    assert (tmp_path / "secret_key").stat().st_mode & 0o777 == 0o600


def test_state_survives_reload(tmp_path: Path) -> None:
    state = State(tmp_path / "state.json")
    assert not state.done("benchmark_loaded")
    state.mark("benchmark_loaded")
    state.mark("baselines", {"odometry:wheel": 3})
    again = State(tmp_path / "state.json")
    assert again.done("benchmark_loaded")
    assert again.data["baselines"] == {"odometry:wheel": 3}


def test_find_baselines_reads_the_generator_layout(tmp_path: Path) -> None:
    for track, method, meta in (
        (
            "odometry",
            "wheel-odometry",
            {"setting": "wheel", "description": "encoders only", "sessions": 2},
        ),
        ("place-recognition", "place-recognizer", {"format": "tum", "monocular": False}),
    ):
        folder = tmp_path / "baselines" / track
        folder.mkdir(parents=True)
        (folder / f"{method}.zip").write_bytes(b"PK\x05\x06" + b"\x00" * 18)
        (folder / f"{method}.json").write_text(json.dumps({"method": method, "track": track, **meta}))
    found = find_baselines(tmp_path)
    assert [(b.track, b.method_name, b.fmt) for b in found] == [
        ("odometry", "wheel-odometry", "tum"),
        ("place-recognition", "place-recognizer", "tum"),
    ]
    assert found[0].archive == (tmp_path / "baselines" / "odometry" / "wheel-odometry.zip").resolve()
    assert found[0].metadata == {"description": "encoders only", "setting": "wheel"}
    assert found[1].metadata == {"monocular": "False"}  # a declared scale-free method gets Sim(3)
    assert find_baselines(tmp_path / "nowhere") == []
    (tmp_path / "baselines" / "odometry" / "broken.json").write_text("{\n  oops")
    with pytest.raises(UserError, match=r"broken.json: line 2: not valid JSON"):
        find_baselines(tmp_path)


def test_prune_processed_deletes_only_old_messages(tmp_path: Path) -> None:
    processed = tmp_path / "processed"
    processed.mkdir()
    old, new = processed / "old.msg", processed / "new.msg"
    old.write_text("{}")
    new.write_text("{}")
    now = time.time()
    os.utime(old, (now - 7200, now - 7200))
    assert prune_processed(tmp_path, now=now) == 1
    assert not old.exists() and new.exists()


def test_stop_kills_a_grandchild_that_ignores_sigterm(tmp_path: Path) -> None:
    stubborn = PARENT_WITH_GRANDCHILD.replace(
        "'import time; time.sleep(600)'",
        "'import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(600)'",
    )
    supervisor = Supervisor(dict(os.environ), lambda _line: None)
    supervisor.add("parent", [sys.executable, "-c", stubborn], tmp_path / "parent.log")
    assert _wait_until(lambda: (tmp_path / "parent.log").read_text().strip() != "")
    grandchild = int((tmp_path / "parent.log").read_text().split()[0])
    time.sleep(0.3)  # let the grandchild install its handler
    supervisor.stop(grace_s=1)
    assert _wait_until(lambda: not _alive(grandchild), 5), "SIGTERM-ignoring grandchild survived"
