"""Load the public read path of a real API on PostgreSQL with 10 000 published entries.

    .venv/bin/python bench/bench_read.py [--entries 10000] [--api-workers 2] [--connections 32]
        [--duration-s 10] [--health-path /api/v1/health/live] [--write]

Prepares a fresh PostgreSQL database (TEST_POSTGRES_URL, default
postgresql://postgres@127.0.0.1:5432/postgres; database `drivebench_bench_read`), loads the tiny
test benchmark and fabricates `--entries` published, scored odometry entries
(tests/leaderboard/fabricate.py), starts `drivebench api --workers N` (uvicorn) against it, then
loads each endpoint with `wrk` (Debian package `wrk`) and reports requests/s and latency
percentiles, plus the board's first-page p50 as a ratio of the health endpoint's p50 measured in
the same run. The HTML leaderboard page (`/leaderboards/odometry`, anonymous, first page, sorted
and deep pages) is loaded in the same run as its JSON endpoint. The targets (issue 9): first page
p99 < 100 ms, >= 300 req/s, p50 within 3x of health. `--write` stores the report in
bench/results/read.txt.

wrk runs on the same 2 cores as the API processes, so the figures include the load generator's
own cost; they are comparable between runs on the same machine, not absolute.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
from sqlalchemy import text

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DATABASE = "drivebench_bench_read"
REDIS_URL = os.environ.get("BENCH_REDIS_URL", "redis://127.0.0.1:6379/15")
_UNITS = {"us": 1e-3, "ms": 1.0, "s": 1e3}


def fresh_database(admin: str) -> str:
    import psycopg

    with psycopg.connect(admin, autocommit=True) as conn:
        conn.execute(f"DROP DATABASE IF EXISTS {DATABASE} WITH (FORCE)")  # type: ignore[arg-type]
        conn.execute(f"CREATE DATABASE {DATABASE}")  # type: ignore[arg-type]
    return admin.rsplit("/", 1)[0] + f"/{DATABASE}"


def prepare(url: str, entries: int, work: Path) -> float:
    """Migrate, load the tiny benchmark, fabricate `entries` entries; returns the fabrication time."""
    from app.benchmarks.folder import read_benchmark
    from app.benchmarks.service import load_benchmark
    from app.core import migrations
    from app.core.db import Database
    from tests.leaderboard.fabricate import fabricate_entries
    from tests.service_helpers import write_tiny_benchmark

    migrations.upgrade(url)
    database = Database(url)
    try:
        with database.session() as db:
            load_benchmark(db, read_benchmark(write_tiny_benchmark(work / "bench")))
        started = time.perf_counter()
        with database.session() as db:
            fabricate_entries(db, "odometry", entries)
        elapsed = time.perf_counter() - started
        # Statistics for the planner, as autovacuum would gather them after a bulk load.
        with database.engine.connect() as conn:
            conn.execute(text("ANALYZE"))
            conn.commit()
        return elapsed
    finally:
        database.dispose()


def _ms(text: str) -> float:
    match = re.fullmatch(r"([\d.]+)(us|ms|s)", text)
    if not match:
        raise ValueError(f"unexpected wrk latency {text!r}")
    return float(match.group(1)) * _UNITS[match.group(2)]


def wrk(url: str, connections: int, duration_s: float) -> dict[str, float]:
    """Requests/s, latency percentiles (ms) and non-2xx count of one wrk run."""
    out = subprocess.run(
        ["wrk", "-t2", f"-c{connections}", f"-d{duration_s:g}s", "--latency", url],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    result = {"rps": float(re.search(r"Requests/sec:\s+([\d.]+)", out).group(1))}  # type: ignore[union-attr]
    # Only the distribution: a thread-stats "+/- Stdev" column can read "75.00%" as well.
    distribution = out.split("Latency Distribution", 1)[1]
    for pct in ("50", "75", "90", "99"):
        result[f"p{pct}"] = _ms(re.search(rf"\s{pct}(?:\.0+)?%\s+(\S+)", distribution).group(1))  # type: ignore[union-attr]
    bad = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", out)
    result["non_2xx"] = float(bad.group(1)) if bad else 0.0
    return result


def warm_up(url: str, timeout_s: float = 60.0) -> None:
    """One 200 from `url` (the previous run's queued requests may still hold the database slots:
    a 503 `busy` is waited out); any other error fails loudly."""
    deadline = time.monotonic() + timeout_s
    while True:
        response = httpx.get(url, timeout=30)
        if response.status_code != 503 or time.monotonic() > deadline:
            response.raise_for_status()
            return
        time.sleep(1.0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--entries", type=int, default=10_000)
    parser.add_argument("--api-workers", type=int, default=2)
    parser.add_argument("--connections", type=int, default=32)
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--health-path", default="/api/v1/health/live")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    if shutil.which("wrk") is None:
        print("error: wrk not found: apt-get install -y wrk", file=sys.stderr)
        return 2
    admin = os.environ.get("TEST_POSTGRES_URL", "postgresql://postgres@127.0.0.1:5432/postgres")
    work = Path(tempfile.mkdtemp(prefix="bench-read-"))
    url = fresh_database(admin)
    fabricate_s = prepare(url, args.entries, work)
    from tests.service_helpers import TEST_SESSIONS

    port = 18000 + os.getpid() % 1000
    env = {
        **os.environ,
        "ENVIRONMENT": "production",
        "SECRET_KEY": secrets.token_urlsafe(48),
        "DATABASE_URL": url,
        "BROKER_URL": REDIS_URL,
        "DATA_DIR": str(work / "data"),
        # This tree's code, not whatever checkout the virtualenv's `drivebench` was installed from.
        "PYTHONPATH": str(ROOT),
    }
    drivebench = str(Path(sys.executable).with_name("drivebench"))
    argv = [drivebench, "api", "--host", "127.0.0.1", "--port", str(port), "--workers", str(args.api_workers)]
    api = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(base + args.health_path, timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline or api.poll() is not None:
                raise SystemExit(f"the API did not come up on {base}{args.health_path}")
            time.sleep(0.3)
        session = TEST_SESSIONS[0]
        targets = [
            ("health", args.health_path),
            ("board, first page (100)", "/api/v1/leaderboards/odometry"),
            ("board, page at offset 5000", "/api/v1/leaderboards/odometry?offset=5000"),
            ("board, setting filter", "/api/v1/leaderboards/odometry?setting=stereo"),
            ("board sorted by ATE, first page", "/api/v1/leaderboards/odometry?sort=ate_rmse_m"),
            ("session board, first page", f"/api/v1/leaderboards/odometry/sessions/{session}"),
            ("HTML board, first page (50)", "/leaderboards/odometry"),
            ("HTML board sorted by ATE", "/leaderboards/odometry?sort=ate_rmse_m"),
            ("HTML board, page 100", "/leaderboards/odometry?page=100"),
            ("benchmark", "/api/v1/benchmark"),
            ("status", "/api/v1/status"),
        ]
        results = {}
        load_before = os.getloadavg()
        for name, path in targets:
            warm_up(base + path)
            results[name] = wrk(base + path, args.connections, args.duration_s)
    finally:
        api.terminate()
        api.wait(timeout=30)
    lines = [
        f"# bench_read.py: {args.entries} published entries on PostgreSQL, {args.api_workers} uvicorn "
        f"workers, wrk -t2 -c{args.connections} -d{args.duration_s:g}s",
        f"# {platform.platform()}, {os.cpu_count()} cores, python {platform.python_version()}",
        f"# fabricating and ranking the entries: {fabricate_s:.1f} s",
        f"# load average (1 min) {load_before[0]:.1f} before the runs, {os.getloadavg()[0]:.1f} after: "
        "other jobs on the same cores lengthen the tail",
        "",
        f"{'endpoint':32} {'req/s':>8} "
        + " ".join(f"{h:>8}" for h in ("p50 ms", "p75 ms", "p90 ms", "p99 ms"))
        + f" {'non-2xx':>8}",
    ]
    for name, r in results.items():
        lines.append(
            f"{name:32} {r['rps']:8.0f} {r['p50']:8.2f} {r['p75']:8.2f} {r['p90']:8.2f} {r['p99']:8.2f} "
            f"{r['non_2xx']:8.0f}"
        )
    first = results["board, first page (100)"]
    html = results["HTML board, first page (50)"]
    ratio = first["p50"] / results["health"]["p50"]
    lines += [
        "",
        f"first page p50 / health p50 = {ratio:.2f} (target <= 3)",
        f"first page p99 = {first['p99']:.1f} ms (target < 100), {first['rps']:.0f} req/s (target >= 300)",
        f"HTML first page p50 = {html['p50']:.1f} ms, p99 = {html['p99']:.1f} ms, {html['rps']:.0f} req/s "
        f"(JSON first page in the same run: p50 {first['p50']:.1f} ms, p99 {first['p99']:.1f} ms)",
    ]
    report = "\n".join(lines) + "\n"
    print(report, end="")
    if args.write:
        (ROOT / "bench" / "results" / "read.txt").write_text(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
