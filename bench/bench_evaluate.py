"""drivebench evaluate vs evo (evo_ape + evo_rpe), whole processes, side by side on the same files.

    .venv/bin/python bench/bench_evaluate.py [--sizes 100000,1000000] [--repeat 3] [--repeat-large 1]

Generates TUM files under bench/out/ (gitignored; reused when present): a ~1 m/s ground-robot path
at 100 Hz and a noisy estimate with jittered timestamps. Numbers are printed as in typical SLAM
output: times with 6 decimals (µs), positions 6, quaternions 9. For each size it runs

    drivebench evaluate REF EST --compat evo --align se3 --json
        (evo's settings: the same association and pairs; drivebench also computes rotation ATE/RPE
        and KITTI drift over 5 lengths)
    drivebench evaluate REF EST --json      (the benchmark's defaults: one-to-one, posyaw, 2 s all pairs)
    evo_ape tum REF EST -a                  +  evo_rpe tum REF EST -a --delta 1 --delta_unit f

and reports the best wall time of `--repeat` runs (`--repeat-large` above 200k poses) and the peak
RSS (ru_maxrss of that child, from os.wait4), plus the ratios evo / drivebench. It also checks that
the ATE and RPE numbers agree, and times the parsing of both files in-process (drivebench's reader
against `np.loadtxt`). The machine is shared: the load average is printed with the results.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "out"
BIN = Path(sys.executable).parent


def write_tum(path: Path, t_ns: np.ndarray, p: np.ndarray, q: np.ndarray) -> None:
    """TUM text with µs times, 6-decimal positions and 9-decimal quaternions (exact time text)."""
    sec, frac_us = np.divmod(t_ns // 1000, 1_000_000)
    with path.open("w") as f:
        f.write("# timestamp tx ty tz qx qy qz qw\n")
        rows = zip(sec.tolist(), frac_us.tolist(), p.tolist(), q.tolist(), strict=True)
        f.writelines(
            f"{s}.{us:06d} {x:.6f} {y:.6f} {z:.6f} {qx:.9f} {qy:.9f} {qz:.9f} {qw:.9f}\n"
            for s, us, (x, y, z), (qx, qy, qz, qw) in rows
        )


def make_files(n: int) -> tuple[Path, Path]:
    from scipy.spatial.transform import Rotation

    OUT.mkdir(parents=True, exist_ok=True)
    ref_path, est_path = OUT / f"ref_{n}.txt", OUT / f"est_{n}.txt"
    if ref_path.exists() and est_path.exists():
        return ref_path, est_path
    rng = np.random.default_rng(n)
    t_ns = 1_600_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 10_000_000  # 100 Hz
    yaw = np.cumsum(rng.normal(0.0, 0.004, n))
    p = np.stack(
        [np.cumsum(np.cos(yaw) * 0.01), np.cumsum(np.sin(yaw) * 0.01), 0.05 * np.sin(np.arange(n) / 500.0)],
        axis=1,
    )
    rot = Rotation.from_euler(
        "xyz", np.stack([0.01 * rng.normal(size=n), 0.01 * rng.normal(size=n), yaw], axis=1)
    )
    write_tum(ref_path, t_ns, p, rot.as_quat())
    R0 = Rotation.from_rotvec([0.02, -0.01, 0.7])
    drift = np.cumsum(rng.normal(0.0, 0.0005, (n, 3)), axis=0)
    pe = R0.apply(p + drift + rng.normal(0.0, 0.02, (n, 3))) + np.array([5.0, -3.0, 0.5])
    qe = (R0 * rot * Rotation.from_rotvec(rng.normal(0.0, 0.002, (n, 3)))).as_quat()
    jitter = rng.integers(-2_000_000, 2_000_001, n)  # ±2 ms
    write_tum(est_path, t_ns + jitter, pe, qe)
    return ref_path, est_path


def parse_times(ref: Path, est: Path, repeat: int) -> tuple[float, float]:
    """Best wall seconds of reading both files with drivebench's reader (exact int64 ns times,
    validated) and with `np.loadtxt` (floats only, no validation), in this process."""
    from app.scoring.formats import read_trajectory

    def best_of(read: Callable[[Path], object]) -> float:
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            read(ref)
            read(est)
            times.append(time.perf_counter() - start)
        return min(times)

    return best_of(read_trajectory), best_of(np.loadtxt)


def measure(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall seconds, peak RSS MiB) of one process run."""
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(
            f"failed ({status}): {' '.join(cmd)}\n{proc.stderr.read().decode() if proc.stderr else ''}"
        )
    return wall, usage.ru_maxrss / 1024.0  # Linux: KiB


def best(cmd: list[str], env: dict[str, str], repeat: int) -> tuple[float, float]:
    runs = [measure(cmd, env) for _ in range(repeat)]
    return min(r[0] for r in runs), max(r[1] for r in runs)


def evo_stats(tool: str, args: list[str], env: dict[str, str], tmp: Path) -> dict[str, float]:
    out = tmp / f"{tool}.zip"
    out.unlink(missing_ok=True)
    subprocess.run(
        [str(BIN / tool), *args, "--save_results", str(out), "--no_warnings"],
        env=env,
        check=True,
        capture_output=True,
    )
    with zipfile.ZipFile(out) as archive:
        return json.loads(archive.read("stats.json"))  # type: ignore[no-any-return]


def row(label: str, wall: float, mib: float) -> str:
    return f"  {label:44}{wall:>9.2f}{mib:>10.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", default="100000,1000000")
    parser.add_argument("--repeat", type=int, default=3, help="runs per command (best) up to 200k poses")
    parser.add_argument("--repeat-large", type=int, default=1, help="runs per command above 200k poses")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_evaluate_"))
    env = dict(os.environ, HOME=str(tmp))  # evo keeps its settings under $HOME
    print(
        f"python {sys.version.split()[0]}, numpy {np.__version__}, {os.cpu_count()} cpus, "
        f"load average {os.getloadavg()[0]:.1f} at start"
    )
    for n in [int(s) for s in args.sizes.split(",")]:
        ref, est = make_files(n)
        # evo's defaults (--compat evo) with evo's -a (--align se3)
        evo_like = ["--compat", "evo", "--align", "se3", "--json"]
        ours_evo = [str(BIN / "drivebench"), "evaluate", str(ref), str(est), *evo_like]
        ours_default = [str(BIN / "drivebench"), "evaluate", str(ref), str(est), "--json"]
        ape = [str(BIN / "evo_ape"), "tum", str(ref), str(est), "-a"]
        rpe = [str(BIN / "evo_rpe"), "tum", str(ref), str(est), "-a", "--delta", "1", "--delta_unit", "f"]

        # The numbers agree (so the comparison is of the same work).
        mine = json.loads(
            subprocess.run(ours_evo, env=env, check=True, capture_output=True, text=True).stdout
        )
        evo_ape_stats = evo_stats("evo_ape", ape[1:], env, tmp)
        evo_rpe_stats = evo_stats("evo_rpe", rpe[1:], env, tmp)
        ate_rel = abs(mine["ate"]["trans"]["rmse"] / evo_ape_stats["rmse"] - 1)
        rpe_rel = abs(mine["rpe"]["trans"]["rmse"] / evo_rpe_stats["rmse"] - 1)

        repeat = args.repeat if n <= 200_000 else args.repeat_large
        t_ours, m_ours = best(ours_evo, env, repeat)
        t_def, m_def = best(ours_default, env, repeat)
        t_ape, m_ape = best(ape, env, repeat)
        t_rpe, m_rpe = best(rpe, env, repeat)
        t_evo, m_evo = t_ape + t_rpe, max(m_ape, m_rpe)
        size_mb = (ref.stat().st_size + est.stat().st_size) / 1e6
        print(
            f"\n{n} poses per file ({size_mb:.0f} MB of TUM text), best of {repeat}; drivebench vs evo: "
            f"ATE rmse rel. diff {ate_rel:.1e}, RPE rmse rel. diff {rpe_rel:.1e}"
        )
        print(f"  {'':44}{'wall s':>9}{'peak MiB':>10}")
        print(row("drivebench evaluate (evo settings)", t_ours, m_ours))
        print(row("drivebench evaluate (defaults)", t_def, m_def))
        print(row("evo_ape -a", t_ape, m_ape))
        print(row("evo_rpe -a --delta 1 --delta_unit f", t_rpe, m_rpe))
        print(row("evo_ape + evo_rpe", t_evo, m_evo))
        for label, t, m in (
            ("evo settings", t_ours, m_ours),
            ("defaults", t_def, m_def),
        ):
            print(f"  evo / drivebench ({label}): time {t_evo / t:.1f}x, peak memory {m_evo / m:.1f}x")
        t_parse, t_loadtxt = parse_times(ref, est, repeat)
        print(
            f"  parsing both files in-process: read_trajectory {t_parse:.3f} s "
            f"(np.loadtxt of the same files, floats only: {t_loadtxt:.3f} s)"
        )
        print(f"  load average now {os.getloadavg()[0]:.1f}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
