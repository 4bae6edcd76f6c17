"""Cost of the rank-confidence bootstrap (app.submissions.confidence) at board-rebuild sizes.

Synthetic session results (no database): for E entries of a track with n sessions, the time of
`rank_intervals` for a mean metric (ATE RMSE), a pooled drift (weighted mean), an RMSE over pairs,
a ratio of sums (N_tp/L) and the median, best of `--repeat`. A board rebuild computes one metric
(the track's `rank_by`) for all its entries; scoring one submission computes it for one entry.

    .venv/bin/python bench/bench_confidence.py
    .venv/bin/python bench/bench_confidence.py --entries 1 1000 10000 --sessions 10 74
    .venv/bin/python bench/bench_confidence.py --board 10000   # the page query's tie window

`--board N` also measures what the tie mark costs a board read: N fabricated entries on PostgreSQL
(database `drivebench_bench_confidence`, prepared as bench_read.py prepares its own), the service's
first page and a deep page (offset N - 100) of 100 entries, p50 of 50 reads, with the `LAG` window
and with NULLs in its place.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.scoring.bootstrap import BOOTSTRAP_REPLICATES  # noqa: E402
from app.submissions.confidence import rank_intervals  # noqa: E402


def _session(rng: np.random.Generator) -> dict[str, Any]:
    segments = int(rng.integers(0, 40))
    return {
        "ate": {"trans": {"rmse": float(rng.uniform(0.05, 3.0))}},
        "drift": {"t_err_pct": float(rng.uniform(0.5, 5.0)), "per_length": [{"segments": segments}]},
        "rpe": {"trans": {"rmse": float(rng.uniform(0.01, 0.3)), "n": int(rng.integers(10, 5000))}},
        "n_tp": float(rng.integers(0, 300)),
        "length_m": float(rng.uniform(40, 3700)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--entries", type=int, nargs="+", default=[1, 1000, 10000])
    parser.add_argument("--sessions", type=int, nargs="+", default=[10, 74])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--board", type=int, default=0, help="also time board reads with N entries")
    args = parser.parse_args()
    if args.board:
        board(args.board)
    rng = np.random.default_rng(1)
    print(f"B = {BOOTSTRAP_REPLICATES} replicates; load average {os.getloadavg()[0]:.2f}")
    print(f"{'metric':<16}{'sessions':>9}{'entries':>9}{'best s':>10}{'µs/entry':>10}")
    for n in args.sessions:
        for e in args.entries:
            entries = [[_session(rng) for _ in range(n)] for _ in range(e)]
            for metric in ("ate_rmse_m", "t_err_pct", "rte_m", "n_tp_per_m", "ate_median_m"):
                best = float("inf")
                for _ in range(args.repeat):
                    start = time.perf_counter()
                    rank_intervals(metric, entries)
                    best = min(best, time.perf_counter() - start)
                print(f"{metric:<16}{n:>9}{e:>9}{best:>10.3f}{1e6 * best / e:>10.0f}")


DATABASE = "drivebench_bench_confidence"


def board(n: int) -> None:
    from app.core.db import Database
    from app.leaderboard import repository
    from app.leaderboard.service import leaderboard
    from bench import bench_read
    from bench.bench_read import fresh_database, prepare

    bench_read.DATABASE = DATABASE  # its own database: bench_read.py may run at the same time
    admin = os.environ.get("TEST_POSTGRES_URL", "postgresql://postgres@127.0.0.1:5432/postgres")
    url = fresh_database(admin.replace("postgresql+psycopg://", "postgresql://"))
    with tempfile.TemporaryDirectory() as work:
        prepare(url, n, Path(work))
    database = Database(url)
    from sqlalchemy import null

    def nulls() -> tuple[Any, ...]:
        return (null().label("above_ci_low"), null().label("above_ci_high"))

    with_window = repository._above_columns
    for label, columns in (("with LAG window", with_window), ("NULL instead", nulls)):
        repository._above_columns = columns  # type: ignore[assignment]
        for offset in (0, n - 100):
            times = []
            for _ in range(50):
                with database.session() as db:
                    start = time.perf_counter()
                    leaderboard(db, "odometry", limit=100, offset=offset)
                    times.append(time.perf_counter() - start)
            print(
                f"board of {n}: {label:<16} offset {offset:>6}: p50 {1e3 * statistics.median(times):.2f} ms"
            )
    repository._above_columns = with_window


if __name__ == "__main__":
    main()
