"""The embedded default: `drivebench serve` runs the whole service on one machine, supervised.

Everything lives under the data directory (default `./drivebench-data`):

```
drivebench.db          SQLite database (all state, all files: DESIGN.md §2)
broker/                kombu filesystem transport: queue/, control/, processed/
benchmark/             the generated demo benchmark (first start only)
logs/<child>.log       output of each supervised process
secret_key             the signing key, created once (mode 0600)
state.json             which first-start steps are done (so a restart never redoes them)
serve.lock             held while a supervisor runs on this directory
```

The supervisor starts real processes, exactly as production runs them, only with SQLite and the
filesystem transport: the API (uvicorn), N Celery workers (prefork, one pool process each, so the
time limits apply) and the sweeper loop. A child that exits is restarted with backoff. SIGINT or
SIGTERM stops them all: SIGTERM to each child's process group, then SIGKILL to whatever is left
after the grace period, so no orphan survives (Celery's pool processes are in their worker's group).

First start (nothing in `state.json` yet): migrations, `dataset generate --preset demo`, `dataset
load`, an admin account with a random password and an API token (printed once), then, once the API
answers, the generated baselines are submitted through the REST API like any user's submission.
This module never imports `worker/`: it starts processes by command line.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any
from urllib.parse import unquote, urlsplit

from app.core.datadir import DEFAULT_DATA_DIR  # the one default of every command
from app.core.errors import UserError

ADMIN_NAME = "admin"
ADMIN_EMAIL = "admin@localhost"
DEMO_PRESET = "demo"

#: Seconds a child gets between SIGTERM and SIGKILL on shutdown.
STOP_GRACE_S = 10.0
#: Seconds `serve` waits for the API to answer /api/v1/health before giving up.
HEALTH_TIMEOUT_S = 90.0
#: A child that exits sooner than this after starting counts as a crash loop step.
FAST_EXIT_S = 10.0
#: After this many consecutive fast exits of the API, serve gives up (port taken, broken config).
MAX_FAST_API_EXITS = 3
#: Restart backoff: min(RESTART_CAP_S, RESTART_BASE_S * 2**consecutive_fast_exits) seconds.
RESTART_BASE_S = 1.0
RESTART_CAP_S = 30.0
#: Sweeper pass interval in the embedded default, seconds.
SWEEPER_INTERVAL_S = 5.0
#: Taken broker messages older than this are deleted from broker/processed/.
PROCESSED_RETENTION_S = 3600.0

# The kombu filesystem transport's poll period, seconds: workers and pings wait on it.
FILESYSTEM_POLLING_INTERVAL_S = 0.2


def filesystem_broker_dir(broker_url: str) -> Path | None:
    """`filesystem://localhost/abs/dir` (or `filesystem:///abs/dir`) → Path('/abs/dir'); None for any
    other broker URL. The host part means nothing to the transport; naming one keeps kombu from
    warning "No hostname was supplied" on every connection."""
    parts = urlsplit(broker_url)
    if parts.scheme != "filesystem":
        return None
    path = unquote(parts.path)
    if not path or path == "/":
        raise UserError(
            f"BROKER_URL={broker_url!r}: the filesystem transport needs a folder, e.g. filesystem://localhost/srv/broker"
        )
    return Path(path)


def filesystem_transport_options(broker_url: str) -> dict[str, Any] | None:
    """kombu transport options for a `filesystem://localhost/DIR` broker URL (None for other brokers).

    Every process that sends or receives (API, sweeper, workers) must use the same options. One folder
    serves both directions, so what a producer writes is what a consumer reads. Taken messages are
    renamed into `processed/` on the same file system: that atomic rename is what keeps two workers
    from taking the same message (kombu's default moves them to the temp dir, which may be a copy).
    """
    folder = filesystem_broker_dir(broker_url)
    if folder is None:
        return None
    queue_dir, control_dir, processed_dir = folder / "queue", folder / "control", folder / "processed"
    for directory in (queue_dir, control_dir, processed_dir):
        directory.mkdir(parents=True, exist_ok=True)
    return {
        "data_folder_in": str(queue_dir),
        "data_folder_out": str(queue_dir),
        "control_folder": str(control_dir),
        "store_processed": True,
        "processed_folder": str(processed_dir),
        "polling_interval": FILESYSTEM_POLLING_INTERVAL_S,
    }


@dataclass(frozen=True)
class EmbeddedConfig:
    """What `drivebench serve` was asked for. `data_dir` is made absolute."""

    host: str = "127.0.0.1"
    port: int = 8000
    data_dir: Path = DEFAULT_DATA_DIR
    workers: int = 1
    python: str = sys.executable

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}"

    @property
    def database_url(self) -> str:
        return f"sqlite:///{self.data_dir / 'drivebench.db'}"

    @property
    def broker_url(self) -> str:
        return f"filesystem://localhost{self.data_dir / 'broker'}"

    @property
    def benchmark_dir(self) -> Path:
        return self.data_dir / "benchmark"

    @property
    def log_dir(self) -> Path:
        return self.data_dir / "logs"


def secret_key(data_dir: Path) -> str:
    """The data directory's signing key, created on first use (readable by the owner only)."""
    path = data_dir / "secret_key"
    if path.is_file():
        key = path.read_text(encoding="utf-8").strip()
        if key:
            return key
    key = secrets.token_urlsafe(48)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as handle:
        handle.write(key + "\n")
    return key


def child_environment(config: EmbeddedConfig, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment of every child: the same variables production sets, pointing into the data dir."""
    env = dict(os.environ if base is None else base)
    env.update(
        {
            "DATA_DIR": str(config.data_dir),
            "DATABASE_URL": config.database_url,
            "BROKER_URL": config.broker_url,
            "SECRET_KEY": secret_key(config.data_dir),
            "PYTHONUNBUFFERED": "1",
        }
    )
    env.setdefault("ENVIRONMENT", "development")
    return env


def drivebench_argv(config: EmbeddedConfig, *args: str) -> list[str]:
    """Command line of a `drivebench` sub-command run with this interpreter."""
    return [config.python, "-m", "app.cli", *args]


def api_argv(config: EmbeddedConfig) -> list[str]:
    return drivebench_argv(config, "api", "--host", config.host, "--port", str(config.port))


def worker_argv(config: EmbeddedConfig, index: int) -> list[str]:
    return drivebench_argv(config, "worker", "--concurrency", "1", "--hostname", f"worker{index}@%h")


def sweeper_argv(config: EmbeddedConfig) -> list[str]:
    return drivebench_argv(config, "sweeper", "--interval", f"{SWEEPER_INTERVAL_S:g}")


# --------------------------------------------------------------------------------------------------
# Processes


def _die_with_parent() -> None:
    """preexec_fn: ask Linux to SIGTERM this child if the supervisor dies (even by SIGKILL)."""
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


@dataclass
class Child:
    """One supervised process and its restart bookkeeping."""

    name: str
    argv: list[str]
    log_path: Path
    process: subprocess.Popen[bytes] | None = None
    started_at: float = 0.0
    fast_exits: int = 0
    restarts: int = 0
    next_start_at: float = 0.0

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None


class Supervisor:
    """Starts children in their own process groups, restarts the ones that exit, stops them all."""

    def __init__(self, env: Mapping[str, str], out: Callable[[str], None]) -> None:
        self.env = dict(env)
        self.out = out
        self.children: list[Child] = []

    def add(self, name: str, argv: list[str], log_path: Path) -> Child:
        child = Child(name=name, argv=argv, log_path=log_path)
        self.children.append(child)
        self._start(child)
        return child

    def _start(self, child: Child) -> None:
        child.log_path.parent.mkdir(parents=True, exist_ok=True)
        with child.log_path.open("ab") as log:
            child.process = subprocess.Popen(
                child.argv,
                env=self.env,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                # Own process group: a terminal's Ctrl-C reaches only the supervisor, which then
                # stops children in order; killpg reaches the pool processes of a Celery worker too.
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        child.started_at = time.monotonic()
        self.out(f"started {child.name} (pid {child.process.pid}, log {child.log_path})")

    def poll(self, now: float | None = None) -> list[Child]:
        """Restart children that exited (with backoff); returns the children that exited this call."""
        now = time.monotonic() if now is None else now
        exited: list[Child] = []
        for child in self.children:
            if child.process is None:
                if now >= child.next_start_at:
                    child.restarts += 1
                    self._start(child)
                continue
            code = child.process.poll()
            if code is None:
                continue
            exited.append(child)
            _kill_group(child.process.pid, signal.SIGKILL)  # its pool processes, if any survived it
            ran_s = now - child.started_at
            child.fast_exits = child.fast_exits + 1 if ran_s < FAST_EXIT_S else 0
            delay = min(RESTART_CAP_S, RESTART_BASE_S * 2.0 ** max(0, child.fast_exits - 1))
            self.out(
                f"{child.name} (pid {child.process.pid}) exited with code {code}; restarting in {delay:g} s"
            )
            child.process = None
            child.next_start_at = now + delay
        return exited

    def stop(self, grace_s: float = STOP_GRACE_S) -> None:
        """SIGTERM every child's group, wait up to `grace_s`, then SIGKILL what is left."""
        live = [c.process for c in self.children if c.process is not None and c.process.poll() is None]
        for process in live:
            _kill_group(process.pid, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for process in live:
            remaining = max(0.0, deadline - time.monotonic())
            try:
                process.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                self.out(f"pid {process.pid} did not stop within {grace_s:g} s; killing it")
        for process in live:
            # Whatever is left of the group (a pool process that outlived its worker, a leader that
            # ignored SIGTERM). Only groups of children started here, whose leader was just waited
            # for: exited children's groups were killed when poll() saw them exit.
            _kill_group(process.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.wait(timeout=5)


def _kill_group(pgid: int, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, sig)


def run_step(
    config: EmbeddedConfig,
    env: Mapping[str, str],
    args: Sequence[str],
    *,
    log: Path,
    timeout_s: float = 600.0,
) -> str:
    """Run one `drivebench` command to completion; its stdout is returned, everything is logged."""
    argv = drivebench_argv(config, *args)
    log.parent.mkdir(parents=True, exist_ok=True)
    process = subprocess.Popen(
        argv,
        env=dict(env),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=_die_with_parent,
    )
    try:
        stdout_b, stderr_b = process.communicate(timeout=timeout_s)
    except BaseException:
        # Ctrl-C or timeout while a step runs: never leave it behind.
        _kill_group(process.pid, signal.SIGKILL)
        process.wait()
        raise
    stdout, stderr = stdout_b.decode(errors="replace"), stderr_b.decode(errors="replace")
    with log.open("a", encoding="utf-8") as handle:
        handle.write(f"$ drivebench {' '.join(args)}\n{stdout}{stderr}")
    if process.returncode != 0:
        last = (stderr.strip() or stdout.strip() or "no output").splitlines()[-1]
        raise UserError(
            f"`drivebench {' '.join(args)}` failed (exit {process.returncode}): {last}; see {log}"
        )
    return stdout


# --------------------------------------------------------------------------------------------------
# First start


class State:
    """`state.json`: the first-start steps already done, so that a restart never repeats them."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.data: dict[str, Any] = {}
        if path.is_file():
            self.data = json.loads(path.read_text(encoding="utf-8"))

    def done(self, step: str) -> bool:
        return bool(self.data.get(step))

    def mark(self, step: str, value: Any = True) -> None:
        self.data[step] = value
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.data, indent=2, sort_keys=True), encoding="utf-8")
        tmp.replace(self.path)


@dataclass(frozen=True)
class Baseline:
    """A generated baseline submission: archive, track, method name and declared format."""

    archive: Path
    track: str
    method_name: str
    fmt: str = "tum"
    metadata: Mapping[str, str] = field(default_factory=dict)


#: Metadata keys of a baseline's `<method>.json` that are sent as submission form fields.
BASELINE_FORM_FIELDS = (
    "description",
    "setting",
    "monocular",
    "runtime_s",
    "hardware",
    "paper_url",
    "code_url",
)


def find_baselines(benchmark_dir: Path) -> list[Baseline]:
    """Baselines the generator wrote (`app.benchmarks.baselines`): `baselines/<track>/<method>.zip`
    beside `<method>.json` = {"method", "track", "format", "setting", "description", ...}, in a
    stable order (track, method)."""
    root = benchmark_dir / "baselines"
    if not root.is_dir():
        return []
    baselines = []
    for meta_path in sorted(root.glob("*/*.json")):
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise UserError(f"{meta_path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
        archive = meta_path.with_suffix(".zip")
        if not isinstance(meta, dict) or not archive.is_file():
            raise UserError(f"{meta_path}: expected a JSON object beside {archive.name}")
        baselines.append(
            Baseline(
                archive=archive.resolve(),
                track=str(meta.get("track") or meta_path.parent.name),
                method_name=str(meta.get("method") or meta_path.stem),
                fmt=str(meta.get("format") or "tum"),
                metadata={k: str(meta[k]) for k in BASELINE_FORM_FIELDS if meta.get(k) is not None},
            )
        )
    return baselines


@contextlib.contextmanager
def _database(config: EmbeddedConfig) -> Iterator[Any]:
    from app.core.db import Database

    database = Database(config.database_url)
    try:
        yield database
    finally:
        database.dispose()


def first_start(
    config: EmbeddedConfig, env: Mapping[str, str], state: State, out: Callable[[str], None]
) -> dict[str, str] | None:
    """Steps before the processes start. Returns the admin credentials when created now."""
    log = config.log_dir / "setup.log"
    out("applying database migrations")
    run_step(config, env, ["db", "upgrade"], log=log)
    if not state.done("benchmark_generated"):
        out(f"generating the demo benchmark in {config.benchmark_dir}")
        run_step(
            config, env, ["dataset", "generate", str(config.benchmark_dir), "--preset", DEMO_PRESET], log=log
        )
        state.mark("benchmark_generated")
    if not state.done("benchmark_loaded"):
        out("loading the benchmark into the database")
        run_step(config, env, ["dataset", "load", str(config.benchmark_dir)], log=log)
        state.mark("benchmark_loaded")
    credentials = None
    if not state.done("admin_created"):
        # In this process, not through `drivebench user create`: a password on a command line is
        # visible to every local user in the process list.
        password = secrets.token_urlsafe(18)
        with _database(config) as database, database.session() as db:
            from app.accounts.service import create_token, create_user

            admin = create_user(db, ADMIN_NAME, ADMIN_EMAIL, password, admin=True)
            # Expires like any token (DESIGN §6); `drivebench token create admin` makes a new one.
            from app.core.settings import Settings

            lifetime_days = Settings().token_lifetime_days  # TOKEN_LIFETIME_DAYS, as for any token
            token = create_token(db, admin, "drivebench-serve", lifetime_days=lifetime_days).plaintext
        state.mark("admin_created")
        credentials = {"user": ADMIN_NAME, "password": password, "token": token}
    return credentials


class BaselinePublisher:
    """Submits the generated baselines through the REST API (as any user would, marked `baseline`)
    and publishes each once it is scored, so the leaderboards show them. Progress is kept in
    `state.json` (`baselines`: key → submission id, `baselines_done`: ids published or given up),
    so a restart finishes what an interrupted first start began and never submits twice."""

    def __init__(
        self, config: EmbeddedConfig, state: State, out: Callable[[str], None], *, token: str | None = None
    ) -> None:
        self.config = config
        self.state = state
        self.out = out
        self._token = token

    @property
    def submitted(self) -> dict[str, int]:
        return {str(k): int(v) for k, v in dict(self.state.data.get("baselines", {})).items()}

    @property
    def done_ids(self) -> set[int]:
        return {int(i) for i in self.state.data.get("baselines_done", [])}

    @property
    def pending(self) -> list[int]:
        return sorted(set(self.submitted.values()) - self.done_ids)

    @property
    def finished(self) -> bool:
        return self.state.done("baselines_submitted") and not self.pending

    def _client(self) -> Any:
        from app.client import ClientConfig, DrivebenchClient

        if self._token is None:
            # Not the admin's printed token (never stored): a short-lived one for this job.
            from app.accounts.service import create_token, get_user_by_name

            with _database(self.config) as database, database.session() as db:
                admin = get_user_by_name(db, ADMIN_NAME)
                self._token = create_token(db, admin, "drivebench-serve-baselines", lifetime_days=1).plaintext
        return DrivebenchClient(ClientConfig(server=self.config.url, token=self._token))

    def submit_all(self) -> None:
        if self.state.done("baselines_submitted"):
            return
        baselines = find_baselines(self.config.benchmark_dir)
        submitted = self.submitted
        todo = [b for b in baselines if f"{b.track}:{b.method_name}" not in submitted]
        if todo:
            with self._client() as client:
                for baseline in todo:
                    body = client.submit(
                        baseline.archive,
                        track=baseline.track,
                        method_name=baseline.method_name,
                        fmt=baseline.fmt,
                        metadata={**baseline.metadata, "baseline": "true"},
                    )
                    submitted[f"{baseline.track}:{baseline.method_name}"] = int(body["id"])
                    self.state.mark("baselines", submitted)
                    what = f"baseline {baseline.method_name} on {baseline.track}"
                    self.out(f"submitted {what} (submission {body['id']})")
        self.state.mark("baselines_submitted")

    def publish_scored(self) -> None:
        """Publish the pending baselines that are scored; give up on those that cannot be."""
        pending = self.pending
        if not pending:
            return
        done = self.done_ids
        with self._client() as client:
            for submission_id in pending:
                status = str(client.status(submission_id).get("status"))
                if status == "scored":
                    client.publish(submission_id)
                    self.out(f"baseline submission {submission_id} scored and published")
                elif status in ("rejected", "failed", "cancelled", "withdrawn"):
                    self.out(f"baseline submission {submission_id} ended {status}; not published")
                else:
                    continue
                done.add(submission_id)
                self.state.mark("baselines_done", sorted(done))


def wait_for_health(url: str, api: Child, timeout_s: float, should_stop: Callable[[], bool]) -> bool:
    import httpx

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not should_stop():
        if not api.running and api.fast_exits >= MAX_FAST_API_EXITS:
            return False
        with contextlib.suppress(httpx.HTTPError):
            if httpx.get(f"{url}/api/v1/health", timeout=2.0).status_code == 200:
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
