"""`drivebench dataset …`: make, import and export benchmark folders (DESIGN §3, §9).

```
drivebench dataset generate OUT [--preset demo|paper] [--seed N]
drivebench dataset import-drive RAW OUT
drivebench dataset export-public BENCH OUT
```

Each sub-command is one `_add_<name>(sub)` function listed in `SUBCOMMANDS`; another command of the
group (e.g. `dataset load`) is one more such function appended there. Heavy modules are imported
inside the handlers so that `drivebench --help` stays fast.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer seed, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer seed, got {text!r}")
    return value


def run_generate(args: argparse.Namespace) -> int:
    from app.benchmarks.generate import generate_benchmark

    started = time.perf_counter()
    report = generate_benchmark(args.out, args.preset, args.seed)
    elapsed = time.perf_counter() - started
    print(
        f"wrote {report.root}: {report.sessions} sessions, {report.images} images, "
        f"{report.length_m / 1000.0:.1f} km, {report.duration_s / 3600.0:.1f} h, "
        f"{len(report.baselines)} baseline archives ({elapsed:.1f} s)"
    )
    return 0


def run_import_drive(args: argparse.Namespace) -> int:
    from app.benchmarks.importers import import_drive

    report = import_drive(args.raw, args.out)
    print(f"wrote {report.root}: {report.sessions} sessions of {report.locations} locations")
    for warning in report.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    return 0


def run_export_public(args: argparse.Namespace) -> int:
    from app.benchmarks.export import export_public

    report = export_public(args.bench, args.out)
    print(
        f"wrote {report.root}: {report.sessions} sessions, ground truth of {report.groundtruth_sessions} "
        "train sessions (test ground truth withheld)"
    )
    return 0


def _add_generate(sub: Any) -> None:
    parser: argparse.ArgumentParser = sub.add_parser(
        "generate",
        help="generate a DRIVE-like benchmark with baseline submissions",
        description=(
            "Simulate a Segway-DRIVE-like benchmark into the new folder OUT: floor plans, sessions "
            "over months, wheel odometry from simulated encoder ticks, lidar-like ground truth, and "
            "baseline submission archives under OUT/baselines/<track>/. Deterministic for a seed."
        ),
    )
    parser.add_argument("out", type=Path, metavar="OUT", help="output folder (new or empty)")
    parser.add_argument(
        "--preset",
        choices=("demo", "paper"),
        default="demo",
        help="demo: 3 locations, 15 short sessions; paper: the paper's Table I (8 locations, 74 sessions)",
    )
    parser.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    parser.set_defaults(handler=run_generate)


def _add_import_drive(sub: Any) -> None:
    parser: argparse.ArgumentParser = sub.add_parser(
        "import-drive",
        help="import real Segway DRIVE downloads into a benchmark folder",
        description=(
            "Read a folder of DRIVE downloads (per session *_T_Wl_C.txt lidar reference, *_T_Cp0_C.txt "
            "encoder reference, the calibration yaml and, where present, the ROS1 bag) and write a "
            "benchmark folder OUT. See app/benchmarks/importers/drive.py for the file-name rules."
        ),
    )
    parser.add_argument("raw", type=Path, metavar="RAW", help="folder with the downloaded files")
    parser.add_argument("out", type=Path, metavar="OUT", help="output folder (new or empty)")
    parser.set_defaults(handler=run_import_drive)


def _add_export_public(sub: Any) -> None:
    parser: argparse.ArgumentParser = sub.add_parser(
        "export-public",
        help="write the participants' copy of a benchmark (no hidden ground truth)",
        description=(
            "Copy what participants may have: benchmark.yaml (marked public_copy), calibration, "
            "image timestamps, wheel odometry, and the ground truth of train sessions only."
        ),
    )
    parser.add_argument("bench", type=Path, metavar="BENCH", help="benchmark folder")
    parser.add_argument("out", type=Path, metavar="OUT", help="output folder (new or empty)")
    parser.set_defaults(handler=run_export_public)


def _add_load(sub: Any) -> None:
    # `dataset load BENCH` belongs to the service (it writes the database): defined there.
    from app.commands.service import add_dataset_load

    add_dataset_load(sub)


SUBCOMMANDS: list[Callable[[Any], None]] = [_add_generate, _add_import_drive, _add_export_public, _add_load]


def register(subparsers: Any) -> None:
    group: argparse.ArgumentParser = subparsers.add_parser(
        "dataset",
        help="generate, import and export benchmark folders",
        description="Benchmark folders (DESIGN §3.2): generate, import real DRIVE data, export.",
    )
    sub = group.add_subparsers(dest="dataset_command", metavar="SUBCOMMAND", required=True)
    for add in SUBCOMMANDS:
        add(sub)
