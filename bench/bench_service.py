"""Time the service's data path on the demo benchmark: load, upload, score, rank.

    .venv/bin/python bench/bench_service.py [--backend sqlite|postgresql|both] [--preset demo|paper] [--write]

Generates the benchmark (`--preset`, seed 0) under bench/out/service/, then per backend, on a fresh
migrated database: `dataset load` (ground truth into the database), every generated baseline
uploaded through the real HTTP API (FastAPI TestClient: multipart, quota lock, streamed storage,
archive checks, commit, task published to a throwaway Redis database or, without Redis, discarded),
scored by `score_submission` exactly as a worker does (claim, then score), and each leaderboard
queried. PostgreSQL: TEST_POSTGRES_URL (default postgresql://postgres@127.0.0.1:5432/postgres).
`--write` stores the report in bench/results/service-<preset>.txt.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "out" / "service"
sys.path.insert(0, str(ROOT))


def best_of(fn: Any, repeat: int = 3) -> tuple[float, Any]:
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return min(times), result


def fresh_database(backend: str) -> str:
    from app.core import migrations

    if backend == "sqlite":
        path = OUT / "bench.db"
        for suffix in ("", "-wal", "-shm"):
            Path(f"{path}{suffix}").unlink(missing_ok=True)
        url = f"sqlite:///{path}"
    else:
        import psycopg

        admin = os.environ.get("TEST_POSTGRES_URL", "postgresql://postgres@127.0.0.1:5432/postgres")
        with psycopg.connect(admin, autocommit=True) as conn:
            conn.execute("DROP DATABASE IF EXISTS drivebench_bench WITH (FORCE)")
            conn.execute("CREATE DATABASE drivebench_bench")
        url = admin.rsplit("/", 1)[0] + "/drivebench_bench"
    migrations.upgrade(url)
    return url


def run(backend: str, bench_dir: Path) -> list[str]:
    from fastapi.testclient import TestClient

    from app.accounts.service import create_token, create_user
    from app.benchmarks.folder import read_benchmark
    from app.benchmarks.service import load_benchmark
    from app.core.db import Database
    from app.core.settings import Settings
    from app.main import create_app
    from app.submissions.scoring import claim_submission, score_submission

    url = fresh_database(backend)
    database = Database(url)
    lines = [f"backend {backend}"]
    start = time.perf_counter()
    with database.session() as db:
        report = load_benchmark(db, read_benchmark(bench_dir))
    lines.append(f"  dataset load: {time.perf_counter() - start:.2f} s ({report.summary()})")
    with database.session() as db:
        admin = create_user(db, "host", "host@example.org", "bench-password", admin=True)
        token = create_token(db, admin, "bench", lifetime_days=1).plaintext
    settings = Settings(
        environment="test",
        secret_key="x" * 40,
        database_url=url,
        broker_url="redis://127.0.0.1:6379/12",
    )
    headers = {"Authorization": f"Bearer {token}"}
    with TestClient(create_app(settings)) as client:
        for meta in sorted(bench_dir.glob("baselines/*/*.json")):
            info = json.loads(meta.read_text())
            archive = meta.with_suffix(".zip")
            data = {"track": meta.parent.name, "method_name": meta.stem, "format": info.get("format", "tum")}
            t0 = time.perf_counter()
            response = client.post(
                "/api/v1/submissions",
                headers=headers,
                data=data,
                files={"file": (archive.name, archive.read_bytes())},
            )
            upload_s = time.perf_counter() - t0
            assert response.status_code == 202, response.text
            sub_id = response.json()["id"]
            t1 = time.perf_counter()
            with database.session() as db:
                claim_submission(db, sub_id, worker_id="bench")
            with database.session() as db:
                # Scoring alone (the figures a worker draws afterwards: bench_figures.py).
                outcome = score_submission(db, sub_id, worker_id="bench", figures=False)
            score_s = time.perf_counter() - t1
            lines.append(
                f"  {meta.parent.name:17s} {meta.stem:18s} {archive.stat().st_size / 1e6:5.1f} MB  "
                f"upload {upload_s * 1000:6.0f} ms  score {score_s:5.2f} s  -> {outcome.action}, "
                f"{outcome.sessions} sessions"
            )
        for track in ("odometry", "mapping", "place-recognition"):
            elapsed, response = best_of(
                lambda t=track: client.get(f"/api/v1/leaderboards/{t}?mine=true", headers=headers)
            )
            lines.append(
                f"  leaderboard {track}: {elapsed * 1000:.0f} ms ({len(response.json()['entries'])} entries)"
            )
    database.dispose()
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--backend", choices=["sqlite", "postgresql", "both"], default="both")
    parser.add_argument("--preset", choices=["demo", "paper"], default="demo")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    bench_dir = OUT / args.preset
    if not (bench_dir / "benchmark.yaml").exists():
        shutil.rmtree(bench_dir, ignore_errors=True)
        subprocess.run(
            [
                str(Path(sys.executable).parent / "drivebench"),
                "dataset",
                "generate",
                str(bench_dir),
                "--preset",
                args.preset,
            ],
            check=True,
            capture_output=True,
        )
    lines = [
        f"drivebench service data path on the {args.preset} benchmark (bench/bench_service.py)",
        f"host: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        f"date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}",
    ]
    for backend in ("sqlite", "postgresql") if args.backend == "both" else (args.backend,):
        lines += run(backend, bench_dir)
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.write:
        (ROOT / "bench" / "results" / f"service-{args.preset}.txt").write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
