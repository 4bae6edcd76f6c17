"""Memory of the API and of a worker on hostile inputs (issue 9 §2), before and after the limits.

    .venv/bin/python bench/bench_limits.py [--baseline-tree DIR] [--paper-zip ZIP] [--write]

Inputs, built under bench/out/limits/ (gitignored) with a fixed seed:
- `json-300mb`: a 300 MB JSON body sent chunked to `POST /api/v1/tokens` (no Content-Length);
- `bomb-504mb.zip`: 10 MB of zip holding 45 members of 11.2 MB each (504 MB, ratio ~50, under the
  old 200 ratio limit and the old 512 MiB total), uploaded to the odometry track;
- `valid-365mb.zip`: 33 MB of zip holding 45 valid TUM trajectories of 8.1 MB each (365 MB);
- `valid-122mb.zip`: 15 of those trajectories (122 MB), the most the caps let through;
- a login flood: 20 threads sending wrong logins with random names for 15 s, while the leaderboard
  is read (its median read time idle and under the flood).

Scenarios, each in a fresh process so that the peak resident set (`VmHWM`, `ru_maxrss`) is its own:
- API: `uvicorn --factory app.main:create_app` on a migrated SQLite database with the tiny test
  benchmark and one user; the client streams the input; reported: RSS before the request, the
  process's peak RSS after it, the answer and the time to answer.
- worker: what the scoring task does with an archive before scoring (`archive.session_files`, then
  `parse_trajectory` on every member), in a child process; reported: peak RSS, CPU seconds, outcome.
  `--paper-zip` adds the largest real submission (the paper preset's mapping baseline, from
  `drivebench dataset generate OUT --preset paper`: OUT/baselines/mapping/slam-loop-closed.zip).

`--baseline-tree DIR` runs every scenario a second time on another checkout (e.g. the commit before
the limits: `git archive BASE | tar -x -C DIR`), with the same virtualenv, and prints both side by side.
`--write` stores the report in bench/results/limits.txt.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import resource
import shutil
import socket
import subprocess
import sys
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "out" / "limits"
MEMBERS = 45
SESSION_STAMP = "2018-10-{day:02d}_07-05-{second:02d}"


# ---- inputs ----------------------------------------------------------------------------------------


def _member_name(index: int) -> str:
    return f"B2_F1__{SESSION_STAMP.format(day=1 + index % 28, second=index % 60)}.txt"


def bomb_zip(path: Path) -> Path:
    """45 members of 11.2 MB: '0's with a random digit every 48 bytes (deflate ratio ~50)."""
    if path.exists():
        return path
    import numpy as np

    rng = np.random.default_rng(0)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for index in range(MEMBERS):
            content = np.full(11_200_000, ord("0"), np.uint8)
            spots = np.arange(0, content.size, 48)
            content[spots] = rng.integers(ord("1"), ord("9") + 1, spots.size)
            archive.writestr(_member_name(index), content.tobytes())
    return path


def valid_zip(path: Path, members: int = MEMBERS) -> Path:
    """`members` valid TUM trajectories of 8.1 MB (100 000 poses at 10 Hz each): 45 give 365 MB."""
    if path.exists():
        return path
    import numpy as np

    rng = np.random.default_rng(1)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for index in range(members):
            n = 100_000
            t = 1_538_000_000.0 + 0.1 * np.arange(n)
            xy = np.cumsum(rng.normal(0.0, 0.05, (n, 2)), axis=0)
            lines = "".join(
                f"{t[i]:.6f} {xy[i, 0]:.6f} {xy[i, 1]:.6f} 0.000000 0.000000 0.000000 0.000000 1.000000\n"
                for i in range(n)
            )
            archive.writestr(_member_name(index), lines)
    return path


def json_chunks(total_bytes: int, chunk_bytes: int = 1 << 20) -> Iterator[bytes]:
    yield b'{"name": "t", "login": "alice", "password": "'
    sent = 0
    block = b"x" * chunk_bytes
    while sent < total_bytes:
        yield block
        sent += chunk_bytes
    yield b'"}'


# ---- measuring a process ---------------------------------------------------------------------------


def _status_kib(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"{field} not in /proc/{pid}/status")


def _env(tree: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("DATABASE_", "BROKER_"))}
    env["PYTHONPATH"] = str(tree)
    env.update(extra)
    return env


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


# ---- roles run in a child process under the tree being measured -------------------------------------


def role_setup(data_dir: Path) -> None:
    """Migrate a SQLite database, load the tiny benchmark, create alice; print her token."""
    sys.path.insert(0, os.environ["PYTHONPATH"])
    from app.core import migrations
    from app.core.db import Database
    from tests.service_helpers import load_tiny, make_user, token_for

    url = f"sqlite:///{data_dir / 'drivebench.db'}"
    migrations.upgrade(url)
    database = Database(url)
    with database.session() as db:
        load_tiny(db, data_dir / "bench")
        print(json.dumps(token_for(db, make_user(db, "alice"))))
    database.dispose()


def role_worker(zip_path: Path) -> None:
    """The scoring task's archive handling, then a JSON line with the outcome, peak RSS and CPU."""
    sys.path.insert(0, os.environ["PYTHONPATH"])
    import dataclasses

    from app.benchmarks.naming import filename_to_session
    from app.core.settings import Settings
    from app.scoring.formats import parse_trajectory
    from app.submissions import archive

    settings = Settings(data_dir=OUT)
    fields = {f.name for f in dataclasses.fields(archive.ArchiveLimits)}
    limits = archive.ArchiveLimits(
        **{name: getattr(settings, name.replace("max_files", "max_archive_files")) for name in fields}
    )
    data = zip_path.read_bytes()
    with zipfile.ZipFile(io.BytesIO(data)) as listing:
        sessions = sorted({filename_to_session(name) for name in listing.namelist()})
    start = time.process_time()
    outcome = "parsed"
    poses = 0
    try:
        for file in archive.session_files(data, zip_path.name, sessions, limits):
            poses += len(parse_trajectory(file.content.decode("utf-8"), "tum", source=file.member))
    except archive.InvalidArchive as refused:
        outcome = f"refused: {refused}"
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(
        json.dumps(
            {
                "outcome": outcome[:160],
                "poses": poses,
                "peak_rss_mib": usage.ru_maxrss / 1024,
                "cpu_s": time.process_time() - start,
            }
        )
    )


# ---- scenarios -------------------------------------------------------------------------------------


def api_scenario(tree: Path, what: str, send: Any) -> dict[str, Any]:
    """A fresh API on a fresh database; `send(client, base_url, headers)` makes the one request."""
    import httpx

    data_dir = OUT / "api" / tree.name / what
    shutil.rmtree(data_dir, ignore_errors=True)
    data_dir.mkdir(parents=True)
    setup = subprocess.run(
        [sys.executable, __file__, "--role", "setup", str(data_dir)],
        env=_env(tree),
        capture_output=True,
        text=True,
        check=True,
    )
    headers = json.loads(setup.stdout.strip().splitlines()[-1])
    port = _free_port()
    env = _env(tree, DATA_DIR=str(data_dir), ENVIRONMENT="development")
    api = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uvicorn",
            "--factory",
            "app.main:create_app",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        env=env,
        cwd=str(data_dir),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        with httpx.Client(timeout=600) as client:
            deadline = time.monotonic() + 60
            while True:
                try:
                    client.get(f"{base}/api/v1/benchmark")
                    break
                except httpx.TransportError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.2)
            before = _status_kib(api.pid, "VmRSS") / 1024
            peak_before = _status_kib(api.pid, "VmHWM") / 1024  # start-up's own peak
            start = time.perf_counter()
            try:
                response = send(client, base, headers)
                answer = (
                    response if isinstance(response, str) else f"{response.status_code} {response.text[:150]}"
                )
            except httpx.HTTPError as exc:
                answer = f"connection closed by the server ({type(exc).__name__})"
            seconds = time.perf_counter() - start
            peak = _status_kib(api.pid, "VmHWM") / 1024
    finally:
        api.terminate()
        api.wait(timeout=30)
    return {
        "rss_before_mib": before,
        "peak_before_mib": peak_before,
        "peak_rss_mib": peak,
        "seconds": seconds,
        "answer": answer,
    }


def send_json(client: Any, base: str, _headers: dict[str, str]) -> Any:
    return client.post(
        f"{base}/api/v1/tokens",
        content=json_chunks(300_000_000),
        headers={"Content-Type": "application/json"},
    )


def send_bomb(client: Any, base: str, headers: dict[str, str]) -> Any:
    path = bomb_zip(OUT / "bomb-504mb.zip")
    with path.open("rb") as handle:
        return client.post(
            f"{base}/api/v1/submissions",
            headers=headers,
            data={"track": "odometry", "method_name": "bomb"},
            files={"file": ("bomb.zip", handle, "application/zip")},
        )


def login_flood(client: Any, base: str, _headers: dict[str, str]) -> str:
    """20 threads sending wrong logins with random names for FLOOD_S while the main thread reads
    the leaderboard; the board's median read time idle and under the flood, and what the flood got."""
    import statistics
    import threading
    import uuid
    from collections import Counter

    import httpx

    def board_ms(count: int) -> float:
        times = []
        for _ in range(count):
            start = time.perf_counter()
            client.get(f"{base}/api/v1/leaderboards/odometry")
            times.append(1000 * (time.perf_counter() - start))
        return statistics.median(times)

    idle = board_ms(20)
    stop = time.monotonic() + FLOOD_S
    answers: Counter[int] = Counter()
    lock = threading.Lock()

    def flood() -> None:
        with httpx.Client(timeout=120) as own:
            while time.monotonic() < stop:
                response = own.post(
                    f"{base}/api/v1/tokens",
                    json={"name": "t", "login": uuid.uuid4().hex, "password": "wrong-guess"},
                )
                with lock:
                    answers[response.status_code] += 1

    threads = [threading.Thread(target=flood) for _ in range(20)]
    for thread in threads:
        thread.start()
    time.sleep(1.0)
    loaded = board_ms(20)
    for thread in threads:
        thread.join()
    got = ", ".join(f"{n} x {code}" for code, n in sorted(answers.items()))
    return f"board read p50 {idle:.0f} ms idle, {loaded:.0f} ms under the flood; flood got {got}"


FLOOD_S = 15.0


def worker_scenario(tree: Path, zip_path: Path) -> dict[str, Any]:
    child = subprocess.run(
        [sys.executable, __file__, "--role", "worker", str(zip_path)],
        env=_env(tree),
        capture_output=True,
        text=True,
        check=True,
    )
    result: dict[str, Any] = json.loads(child.stdout.strip().splitlines()[-1])
    return result


def run_all(tree: Path, paper_zip: Path | None) -> dict[str, dict[str, Any]]:
    results = {
        "API: 300 MB JSON to POST /tokens": api_scenario(tree, "json", send_json),
        "API: 10 MB zip expanding to 504 MB": api_scenario(tree, "bomb", send_bomb),
        "API: 20 concurrent wrong logins, random names, 15 s": api_scenario(tree, "flood", login_flood),
        "worker: 33 MB zip expanding to 365 MB": worker_scenario(tree, valid_zip(OUT / "valid-365mb.zip")),
        # The most a worker accepts: 15 x 8.1 MB = 121.5 MB, just under MAX_UNCOMPRESSED_BYTES.
        "worker: 11 MB zip expanding to 122 MB (at the cap)": worker_scenario(
            tree, valid_zip(OUT / "valid-122mb.zip", members=15)
        ),
    }
    if paper_zip is not None:
        results[f"worker: paper preset {paper_zip.name} (largest real)"] = worker_scenario(tree, paper_zip)
    return results


def _row(name: str, result: dict[str, Any]) -> str:
    if "rss_before_mib" in result:
        memory = (
            f"RSS {result['rss_before_mib']:.0f} (peak {result['peak_before_mib']:.0f}) -> "
            f"peak {result['peak_rss_mib']:.0f} MiB, "
            f"{result['seconds']:.1f} s"
        )
    else:
        memory = f"peak {result['peak_rss_mib']:.0f} MiB, {result['cpu_s']:.1f} s CPU"
    answer = result.get("answer") or result["outcome"] + (
        f" ({result['poses']} poses)" if result.get("poses") else ""
    )
    return f"  {name:<58} {memory:<44} {answer}"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--role", choices=["setup", "worker"], help=argparse.SUPPRESS)
    parser.add_argument("target", nargs="?", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--baseline-tree", type=Path, help="another checkout to measure side by side")
    parser.add_argument("--paper-zip", type=Path, help="the paper preset's mapping baseline zip")
    parser.add_argument("--write", action="store_true", help="store the report in bench/results/limits.txt")
    args = parser.parse_args()
    if args.role == "setup":
        role_setup(args.target)
        return
    if args.role == "worker":
        role_worker(args.target)
        return
    OUT.mkdir(parents=True, exist_ok=True)
    trees = [("this tree", ROOT)]
    if args.baseline_tree is not None:
        trees.insert(0, ("baseline", args.baseline_tree.resolve()))
    lines = [
        f"bench_limits on {platform.node()} ({os.cpu_count()} cores), python {platform.python_version()}, "
        f"load {os.getloadavg()[0]:.1f}",
    ]
    for label, tree in trees:
        lines.append(f"{label}: {tree}")
        for name, result in run_all(tree, args.paper_zip).items():
            lines.append(_row(name, result))
            print(lines[-1], flush=True)
    report = "\n".join(lines) + "\n"
    print(report)
    if args.write:
        (ROOT / "bench" / "results" / "limits.txt").write_text(report, encoding="utf-8")


if __name__ == "__main__":
    main()
