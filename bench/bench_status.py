"""The status figures on PostgreSQL with many submissions: the median time from upload to score
(one window-function statement) and the whole status view, p50/p99 over repeated reads.

Fabricates `--submissions` scored submissions (tests/leaderboard/fabricate.py), spreads their upload
times over the past (one every `--spacing-s` seconds, newest now) with a wait of 0-60 s to their
score, marks 5 % of them re-scored (a `rescore` rule event: left out of the median), runs ANALYZE,
then times `SubmissionRepository.upload_to_score_medians` and `views.queue_status` in-process and
prints PostgreSQL's plan of the median statement. `--write` records the output in
bench/results/status.txt.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from datetime import timedelta
from pathlib import Path

from sqlalchemy import text

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DATABASE = "drivebench_bench_status"


def fresh_database(admin: str) -> str:
    import psycopg

    with psycopg.connect(admin, autocommit=True) as conn:
        conn.execute(f"DROP DATABASE IF EXISTS {DATABASE} WITH (FORCE)")  # type: ignore[arg-type]
        conn.execute(f"CREATE DATABASE {DATABASE}")  # type: ignore[arg-type]
    return admin.rsplit("/", 1)[0] + f"/{DATABASE}"


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--submissions", type=int, default=50_000)
    parser.add_argument("--spacing-s", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=50)
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()

    from app.benchmarks.folder import read_benchmark
    from app.benchmarks.service import load_benchmark
    from app.core import migrations
    from app.core.db import Database
    from app.models import utcnow
    from app.submissions import views
    from app.submissions.repository import SubmissionRepository
    from tests.leaderboard.fabricate import fabricate_entries
    from tests.service_helpers import write_tiny_benchmark

    admin = os.environ.get("TEST_POSTGRES_URL", "postgresql://postgres@127.0.0.1:5432/postgres")
    url = fresh_database(admin)
    migrations.upgrade(url)
    database = Database(url)
    lines: list[str] = []
    try:
        with tempfile.TemporaryDirectory() as work, database.session() as db:
            load_benchmark(db, read_benchmark(write_tiny_benchmark(Path(work) / "bench")))
        with database.session() as db:
            fabricate_entries(db, "odometry", args.submissions)
        with database.engine.connect() as conn:
            conn.execute(
                text(
                    "UPDATE submissions SET finished_at = now() - (id * :spacing) * interval '1 second', "
                    "created_at = now() - (id * :spacing + 60 * random()) * interval '1 second'"
                ),
                {"spacing": args.spacing_s},
            )
            conn.execute(
                text(
                    "INSERT INTO rule_events (submission_id, user_id, track_id, kind, detail, created_at) "
                    "SELECT id, user_id, track_id, 'rescore', 'bench', now() FROM submissions "
                    "WHERE id % 20 = 0"
                )
            )
            conn.commit()
            conn.execute(text("ANALYZE"))
            conn.commit()
        now = utcnow()
        medians: list[float] = []
        status: list[float] = []
        with database.session() as db:
            repo = SubmissionRepository(db)
            result = repo.upload_to_score_medians(now - timedelta(hours=24), 100)
            for _ in range(args.repeat):
                started = time.perf_counter()
                repo.upload_to_score_medians(now - timedelta(hours=24), 100)
                medians.append((time.perf_counter() - started) * 1e3)
                started = time.perf_counter()
                views.queue_status(db, now=now)
                status.append((time.perf_counter() - started) * 1e3)
        lines.append(
            f"PostgreSQL, {args.submissions} scored submissions (one every {args.spacing_s:g} s, "
            f"5 % re-scored), {platform.machine()}, load average {os.getloadavg()[0]:.1f}"
        )
        lines.append(
            f"medians: last 24 h {result[0]:.2f} s over {result[1]}, "
            f"last 100 {result[2]:.2f} s over {result[3]}"
        )
        lines.append(
            f"upload_to_score_medians (1 statement): p50 {statistics.median(medians):.2f} ms, "
            f"p99 {_percentile(medians, 0.99):.2f} ms over {args.repeat}"
        )
        lines.append(
            f"queue_status (the whole /status view, 4 statements): p50 {statistics.median(status):.2f} ms, "
            f"p99 {_percentile(status, 0.99):.2f} ms over {args.repeat}"
        )
    finally:
        database.dispose()
    output = "\n".join(lines)
    print(output)
    if args.write:
        (ROOT / "bench" / "results" / "status.txt").write_text(output + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
