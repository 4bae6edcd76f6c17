"""Latency of the health endpoints on real processes, before and after issue 12's heartbeats.

    .venv/bin/python bench/bench_health.py [--requests 300] [--before REF] [--write]

For each tree, the current one ("after") and the code at REF ("before", default: the merge base of
HEAD and main, extracted with `git archive`), on its own fresh PostgreSQL database and Redis
database: migrations, one `drivebench worker` and one `drivebench api` (uvicorn, one process), then
sequential keep-alive GETs of every health path the tree has, timed by the client. The old
`/api/v1/health` pings the workers inside the request and waits the whole ping timeout; the new one
reads heartbeat rows. `--write` stores the report in bench/results/health.txt.

Needs PostgreSQL (TEST_POSTGRES_URL, default postgresql://postgres@127.0.0.1:5432/postgres) and
Redis (TEST_REDIS_URL, default redis://127.0.0.1:6379; database 15 is flushed and used).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import secrets
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tarfile
import time
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx
import psycopg

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "out" / "health"
ADMIN_URL = os.environ.get("TEST_POSTGRES_URL", "postgresql://postgres@127.0.0.1:5432/postgres")
_REDIS = urlsplit(os.environ.get("TEST_REDIS_URL", "redis://127.0.0.1:6379"))
REDIS_URL = f"redis://{_REDIS.hostname or '127.0.0.1'}:{_REDIS.port or 6379}"
PATHS = ("/api/v1/health/live", "/api/v1/health/ready", "/api/v1/health")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def extract(ref: str, dest: Path) -> Path:
    shutil.rmtree(dest, ignore_errors=True)
    dest.mkdir(parents=True)
    archive = subprocess.run(["git", "archive", ref], cwd=ROOT, check=True, capture_output=True).stdout
    tar = dest.with_suffix(".tar")
    tar.write_bytes(archive)
    with tarfile.open(tar) as handle:
        handle.extractall(dest, filter="data")
    tar.unlink()
    return dest


def fresh_database(name: str) -> str:
    with psycopg.connect(ADMIN_URL, autocommit=True) as conn:
        conn.execute(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")  # type: ignore[arg-type]
        conn.execute(f"CREATE DATABASE {name}")  # type: ignore[arg-type]
    return ADMIN_URL.rsplit("/", 1)[0] + f"/{name}"


def start(argv: list[str], env: dict[str, str], cwd: Path, log: Path) -> subprocess.Popen[bytes]:
    with log.open("ab") as handle:
        return subprocess.Popen(
            argv, env=env, cwd=cwd, stdout=handle, stderr=subprocess.STDOUT, start_new_session=True
        )


def stop(proc: subprocess.Popen[bytes]) -> None:
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=20)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


def measure(url: str, n: int) -> dict[str, Any] | None:
    with httpx.Client(timeout=30) as client:
        first = client.get(url)
        if first.status_code == 404:
            return None
        times_ms = []
        for _ in range(n):
            start_s = time.perf_counter()
            response = client.get(url)
            times_ms.append((time.perf_counter() - start_s) * 1000)
            assert response.status_code == 200, (url, response.status_code, response.text)
    times_ms.sort()
    return {
        "n": n,
        "p50_ms": statistics.median(times_ms),
        "p99_ms": times_ms[min(n - 1, round(0.99 * (n - 1)))],
        "max_ms": times_ms[-1],
        "body": first.json(),
    }


def run_tree(label: str, tree: Path, requests: int) -> dict[str, dict[str, Any] | None]:
    database_url = fresh_database(f"drivebench_bench_health_{label}")
    broker_url = f"{REDIS_URL}/15"
    import redis

    redis.Redis.from_url(broker_url).flushdb()
    log_dir = OUT / f"logs-{label}"
    shutil.rmtree(log_dir, ignore_errors=True)
    log_dir.mkdir(parents=True)
    env = {
        **os.environ,
        "PYTHONPATH": str(tree),  # ahead of the editable install's finder: this tree's `app`, `worker`
        "ENVIRONMENT": "production",
        "DATABASE_URL": database_url,
        "BROKER_URL": broker_url,
        "SECRET_KEY": secrets.token_urlsafe(48),
        "DATA_DIR": str(OUT / f"data-{label}"),
        "PROMETHEUS_MULTIPROC_DIR": str(OUT / f"metrics-{label}"),
    }
    shutil.rmtree(env["PROMETHEUS_MULTIPROC_DIR"], ignore_errors=True)
    os.makedirs(env["PROMETHEUS_MULTIPROC_DIR"])
    cli = [sys.executable, "-m", "app.cli"]
    subprocess.run([*cli, "db", "upgrade"], env=env, cwd=tree, check=True, capture_output=True)
    port = free_port()
    worker = start([*cli, "worker", "--hostname", f"bench-{label}@%h"], env, tree, log_dir / "worker.log")
    api = start([*cli, "api", "--host", "127.0.0.1", "--port", str(port)], env, tree, log_dir / "api.log")
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                body = httpx.get(f"{base}/api/v1/health", timeout=5).json()
                if body.get("workers") == 1:
                    break
            except (httpx.HTTPError, ValueError):
                pass
            if time.monotonic() > deadline:
                raise SystemExit(f"{label}: the service did not report one worker; see {log_dir}")
            time.sleep(0.5)
        results = {}
        for path in PATHS:
            # The old /health waits the 1 s ping timeout per call: a few calls are enough.
            n = requests if label == "after" or path != "/api/v1/health" else min(requests, 20)
            results[path] = measure(f"{base}{path}", n)
        return results
    finally:
        stop(api)
        stop(worker)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--requests", type=int, default=300)
    parser.add_argument("--before", help="git ref of the old code (default: merge base of HEAD and main)")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    before_ref = (
        args.before
        or subprocess.run(
            ["git", "merge-base", "HEAD", "main"], cwd=ROOT, check=True, capture_output=True, text=True
        ).stdout.strip()
    )
    OUT.mkdir(parents=True, exist_ok=True)
    before = run_tree("before", extract(before_ref, OUT / "before-tree"), args.requests)
    after = run_tree("after", ROOT, args.requests)

    lines = [
        "# bench/bench_health.py: sequential keep-alive GETs, one uvicorn process, one Celery worker,",
        "# PostgreSQL + Redis on this host; client-side latency in ms.",
        f"# {platform.node()} {platform.processor() or platform.machine()} python {platform.python_version()}"
        f" cores={os.cpu_count()}; before = {before_ref[:12]}",
        f"{'tree':<7} {'path':<22} {'n':>5} {'p50_ms':>9} {'p99_ms':>9} {'max_ms':>9}  body",
    ]
    for label, results in (("before", before), ("after", after)):
        for path in PATHS:
            result = results[path]
            if result is None:
                lines.append(f"{label:<7} {path:<22} {'(no such endpoint)':>35}")
                continue
            lines.append(
                f"{label:<7} {path:<22} {result['n']:>5} {result['p50_ms']:>9.2f} {result['p99_ms']:>9.2f}"
                f" {result['max_ms']:>9.2f}  {result['body']}"
            )
    old, new = before["/api/v1/health"], after["/api/v1/health"]
    if old and new:
        lines.append(f"/api/v1/health p50 before/after: {old['p50_ms'] / new['p50_ms']:.0f}x faster")
    report = "\n".join(lines)
    print(report)
    if args.write:
        (ROOT / "bench" / "results" / "health.txt").write_text(report + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
