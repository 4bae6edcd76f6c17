"""Time `drivebench dataset generate` for both presets, as whole processes.

    .venv/bin/python bench/bench_generate.py [--repeat 2] [--seed 0] [--write]

For each preset it runs `drivebench dataset generate OUT --preset P --seed S` into a fresh folder
under bench/out/ (gitignored), `--repeat` times, and reports the best wall time, the peak RSS of
the child (ru_maxrss from os.wait4), the output size, what was generated (sessions, images, km,
hours, baseline archives) and whether the repeated runs wrote byte-identical trees (SHA-256 over
all files), and how the written ground truth's path length compares with benchmark.yaml's
length_m (the true camera path). `--write` also stores the report in bench/results/generate.txt.
The requirement it checks: the paper preset (Table I, 74 sessions) generates in under 2 minutes.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "out" / "generate"
BIN = Path(sys.executable).parent


def tree_digest(root: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def tree_size(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def run(preset: str, seed: int, out: Path) -> tuple[float, int, str]:
    if out.exists():
        shutil.rmtree(out)
    cmd = [str(BIN / "drivebench"), "dataset", "generate", str(out), "--preset", preset, "--seed", str(seed)]
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    elapsed = time.perf_counter() - start
    stdout = proc.stdout.read() if proc.stdout else ""
    stderr = proc.stderr.read() if proc.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{stderr}")
    return elapsed, usage.ru_maxrss // 1024, stdout.strip()


def groundtruth_lengths(root: Path) -> str:
    """One line: groundtruth.txt path length against benchmark.yaml's length_m (true camera path)."""
    sys.path.insert(0, str(ROOT))
    from app.benchmarks.folder import read_benchmark

    bench = read_benchmark(root)
    ratios, gt_total, yaml_total = [], 0.0, 0.0
    for session in bench.spec.sessions:
        if session.groundtruth and session.length_m:
            gt = bench.groundtruth(session.name).path_length_m()
            ratios.append(gt / session.length_m - 1.0)
            gt_total += gt
            yaml_total += session.length_m
    excess = 100 * (gt_total / yaml_total - 1)
    return (
        f"  groundtruth.txt path length vs length_m (true camera path), {len(ratios)} sessions: "
        f"total {gt_total / 1e3:.2f} km vs {yaml_total / 1e3:.2f} km ({excess:+.2f} %), "
        f"per session {100 * min(ratios):+.2f} … {100 * max(ratios):+.2f} %"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--write", action="store_true", help="store the report in bench/results/")
    args = parser.parse_args()
    lines = [
        "drivebench dataset generate — whole-process timing (bench/bench_generate.py)",
        f"host: {platform.node()} {platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}",
        f"date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, seed {args.seed}, "
        f"best of {args.repeat}",
        "",
    ]
    for preset in ("demo", "paper"):
        times, digests = [], []
        rss, summary, size = 0, "", 0
        for k in range(args.repeat):
            out = OUT / f"{preset}-{k}"
            elapsed, rss_k, summary = run(preset, args.seed, out)
            times.append(elapsed)
            rss = max(rss, rss_k)
            digests.append(tree_digest(out))
            size = tree_size(out)
        identical = "yes" if len(set(digests)) == 1 else "NO"
        lines += [
            f"preset {preset}: best {min(times):.1f} s (runs: {', '.join(f'{t:.1f}' for t in times)}), "
            f"peak RSS {rss} MiB, output {size / 1e6:.0f} MB",
            f"  {summary}",
            f"  byte-identical across runs: {identical} (sha256 {digests[0][:16]})",
            groundtruth_lengths(OUT / f"{preset}-0"),
        ]
        if preset == "paper":
            verdict = "meets" if min(times) < 120.0 else "MISSES"
            lines.append(f"  {verdict} the < 2 min requirement for the paper preset")
        lines.append("")
    report = "\n".join(lines)
    print(report)
    if args.write:
        (ROOT / "bench" / "results").mkdir(parents=True, exist_ok=True)
        (ROOT / "bench" / "results" / "generate.txt").write_text(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
