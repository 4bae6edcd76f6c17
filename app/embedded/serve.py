"""`drivebench serve`: lock the data directory, run the first start, start the children, submit
the baselines, then supervise until SIGINT or SIGTERM.
"""

from __future__ import annotations

import contextlib
import fcntl
import signal
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from app.core.errors import UserError
from app.embedded.baselines import BaselinePublisher
from app.embedded.config import EmbeddedConfig, api_argv, child_environment, sweeper_argv, worker_argv
from app.embedded.first_start import State, first_start
from app.embedded.supervisor import MAX_FAST_API_EXITS, Child, Supervisor

#: Seconds `serve` waits for the API to answer /api/v1/health/ready before giving up.
HEALTH_TIMEOUT_S = 90.0
#: Taken broker messages older than this are deleted from broker/processed/.
PROCESSED_RETENTION_S = 3600.0


def wait_for_health(url: str, api: Child, timeout_s: float, should_stop: Callable[[], bool]) -> bool:
    import httpx

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not should_stop():
        if not api.running and api.fast_exits >= MAX_FAST_API_EXITS:
            return False
        with contextlib.suppress(httpx.HTTPError):
            if httpx.get(f"{url}/api/v1/health/ready", timeout=2.0).status_code == 200:
                return True
        time.sleep(0.3)
    return False


def prune_processed(broker_dir: Path, now: float | None = None) -> int:
    """Delete taken messages older than the retention period from `broker/processed/`."""
    now = time.time() if now is None else now
    removed = 0
    processed = broker_dir / "processed"
    if not processed.is_dir():
        return 0
    for path in processed.iterdir():
        with contextlib.suppress(FileNotFoundError):
            if now - path.stat().st_mtime > PROCESSED_RETENTION_S:
                path.unlink()
                removed += 1
    return removed


def check_port_free(host: str, port: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            raise UserError(f"--port {port}: cannot listen on {host}:{port} ({exc.strerror})") from exc


@contextlib.contextmanager
def _directory_lock(path: Path) -> Any:
    handle: IO[str] = path.open("a")
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise UserError(
                f"{path.parent}: another `drivebench serve` is using this data directory"
            ) from exc
        yield
    finally:
        handle.close()


def serve(config: EmbeddedConfig, out: Callable[[str], None] | None = None) -> int:
    """Run the embedded service until SIGINT/SIGTERM. Returns the exit code."""
    emit = out or (lambda line: print(f"[serve] {line}", flush=True))
    if config.workers < 1:
        raise UserError(f"--workers {config.workers}: need at least one worker")
    config.data_dir.mkdir(parents=True, exist_ok=True)
    stop_requested: list[int] = []

    def request_stop(signum: int, _frame: Any) -> None:
        stop_requested.append(signum)

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    supervisor: Supervisor | None = None
    try:
        with _directory_lock(config.data_dir / "serve.lock"):
            check_port_free(config.host, config.port)
            env = child_environment(config)
            state = State(config.data_dir / "state.json")
            credentials = first_start(config, env, state, emit)
            if stop_requested:
                return 130
            supervisor = Supervisor(env, emit)
            api = supervisor.add("api", api_argv(config), config.log_dir / "api.log")
            for index in range(1, config.workers + 1):
                supervisor.add(
                    f"worker{index}", worker_argv(config, index), config.log_dir / f"worker{index}.log"
                )
            supervisor.add("sweeper", sweeper_argv(config), config.log_dir / "sweeper.log")

            def should_stop() -> bool:
                supervisor.poll()
                return bool(stop_requested)

            if not wait_for_health(config.url, api, HEALTH_TIMEOUT_S, should_stop):
                if stop_requested:
                    return 130
                emit(f"the API did not become healthy within {HEALTH_TIMEOUT_S:g} s; see {api.log_path}")
                return 1
            baselines = BaselinePublisher(
                config, state, emit, token=credentials["token"] if credentials is not None else None
            )
            if not baselines.finished:
                try:
                    baselines.submit_all()
                except UserError as exc:  # the service itself is up: report, keep serving
                    emit(f"submitting the baselines failed: {exc}; they are retried on the next start")
            emit(f"drivebench is running at {config.url}  (data in {config.data_dir}; Ctrl-C stops)")
            if credentials is not None:
                emit("admin account created; these credentials are shown only once:")
                emit(f"  user: {credentials['user']}")
                emit(f"  password: {credentials['password']}")
                emit(f"  api token: {credentials['token']}")
                emit(
                    f"  submit: drivebench submit ARCHIVE --track TRACK --method NAME --server {config.url} "
                    "--token TOKEN --wait"
                )
            broker_dir = config.data_dir / "broker"
            last_prune = last_publish = 0.0
            while not stop_requested:
                if not baselines.finished and time.monotonic() - last_publish > 1.0:
                    last_publish = time.monotonic()
                    try:
                        baselines.publish_scored()
                    except UserError as exc:  # the API restarting; try again next round
                        emit(f"publishing baselines: {exc}")
                exited = supervisor.poll()
                if api in exited and api.fast_exits >= MAX_FAST_API_EXITS:
                    emit(f"the API keeps exiting; giving up (see {api.log_path})")
                    return 1
                if time.monotonic() - last_prune > 300:
                    prune_processed(broker_dir)
                    last_prune = time.monotonic()
                time.sleep(0.2)
            emit("stopping")
            return 0
    finally:
        if supervisor is not None:
            supervisor.stop()
            emit("all processes stopped")
        for sig, handler in previous.items():
            signal.signal(sig, handler)
