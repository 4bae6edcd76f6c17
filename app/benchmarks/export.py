"""`drivebench dataset export-public BENCH OUT`: the participants' copy of a benchmark.

Writes what a participant may have and nothing hidden:
- `benchmark.yaml` with `public_copy: true` (so `read_benchmark` knows test ground truth is absent
  by design);
- per session `calibration.yaml`, `image_timestamps.txt`, `odometry.txt` (wheel odometry is a
  method's input) and `imu.txt` when present — copied byte for byte;
- `groundtruth.txt` of `train` sessions only.
Never copied: test-split ground truth, and the `baselines/` folder (simulated baselines are built
from the true motion, so they would leak an approximation of the hidden ground truth).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from app.benchmarks.errors import BenchmarkError
from app.benchmarks.folder import (
    GROUNDTRUTH_FILE,
    IMAGE_TIMESTAMPS_FILE,
    IMU_FILE,
    ODOMETRY_FILE,
    read_benchmark,
    session_dir,
)
from app.benchmarks.spec import BENCHMARK_FILE, CALIBRATION_FILE, Split, dump_yaml_model


@dataclass(frozen=True)
class ExportReport:
    root: Path
    sessions: int
    groundtruth_sessions: int


def export_public(bench: Path | str, out: Path | str) -> ExportReport:
    """Copy the public part of the benchmark folder `bench` into the new folder `out`."""
    source = read_benchmark(bench)
    root = Path(out)
    if root.exists() and any(root.iterdir()):
        raise BenchmarkError(f"{root}: output folder is not empty (choose a new folder)")
    if root.resolve() == source.root.resolve():
        raise BenchmarkError(f"{root}: the public copy must go to another folder than the benchmark")
    root.mkdir(parents=True, exist_ok=True)
    shown = 0
    try:
        for session in source.spec.sessions:
            files = source.files(session.name)
            target = session_dir(root, session.name)
            target.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(files.calibration, target / CALIBRATION_FILE)
            shutil.copyfile(files.image_timestamps, target / IMAGE_TIMESTAMPS_FILE)
            shutil.copyfile(files.odometry, target / ODOMETRY_FILE)
            if files.imu is not None:
                shutil.copyfile(files.imu, target / IMU_FILE)
            if session.split is Split.TRAIN and files.groundtruth is not None:
                shutil.copyfile(files.groundtruth, target / GROUNDTRUTH_FILE)
                shown += 1
        public = source.spec.model_copy(update={"public_copy": True})
        (root / BENCHMARK_FILE).write_text(dump_yaml_model(public), encoding="utf-8")
        read_benchmark(root)  # the copy is itself a valid (public) benchmark folder
    except BaseException:
        shutil.rmtree(root, ignore_errors=True)
        raise
    return ExportReport(root=root, sessions=len(source.spec.sessions), groundtruth_sessions=shown)
