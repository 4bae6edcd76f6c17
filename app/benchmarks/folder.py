"""A benchmark folder on disk (DESIGN §3.2), read into typed objects.

The one module through which the scorer CLI, the service's database loader, the exporter and the
generator's self-check read a benchmark:

```
benchmark.yaml
sessions/<location>/<YYYY-MM-DD_hh-mm-ss>/calibration.yaml       T_VC, T_C_Cp, intrinsics, IMU noise
sessions/<location>/<YYYY-MM-DD_hh-mm-ss>/image_timestamps.txt   frame times (10 Hz), one per line
sessions/<location>/<YYYY-MM-DD_hh-mm-ss>/odometry.txt           wheel odometry T_C(t0)C, TUM
sessions/<location>/<YYYY-MM-DD_hh-mm-ss>/groundtruth.txt        lidar reference T_WL_C, TUM
sessions/<location>/<YYYY-MM-DD_hh-mm-ss>/imu.txt                optional: t wx wy wz ax ay az
```

`read_benchmark(dir)` validates `benchmark.yaml` and checks that every file the definition requires
exists (cheap). `BenchmarkFolder.validate()` additionally parses every file and checks that odometry
and ground truth are stamped at image times. Loaders return `Trajectory` / int64 nanosecond arrays;
every problem is a `BenchmarkError` naming the file (and line or field).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app.benchmarks.errors import (
    BenchmarkError,
    HiddenGroundTruth,
    InvalidBenchmarkFile,
    MissingBenchmarkFile,
    UnknownSession,
)
from app.benchmarks.spec import (
    BENCHMARK_FILE,
    CALIBRATION_FILE,
    BenchmarkSpec,
    CalibrationSpec,
    SessionSpec,
    Split,
    TrackSpec,
    load_benchmark_spec,
    load_calibration,
)
from app.scoring.errors import ScoringError
from app.scoring.trajectory import Trajectory
from app.scoring.types import IntArray

SESSIONS_DIR = "sessions"
IMAGE_TIMESTAMPS_FILE = "image_timestamps.txt"
ODOMETRY_FILE = "odometry.txt"
GROUNDTRUTH_FILE = "groundtruth.txt"
IMU_FILE = "imu.txt"  # optional (imported bags): t wx wy wz ax ay az


@dataclass(frozen=True)
class SessionFiles:
    """Paths of one session's files (`groundtruth` is None when the session has none or it is hidden;
    `imu` is None unless the optional IMU log is present)."""

    directory: Path
    calibration: Path
    image_timestamps: Path
    odometry: Path
    groundtruth: Path | None
    imu: Path | None = None


def session_dir(root: Path, name: str) -> Path:
    """`root/sessions/<location>/<stamp>` for the session `<location>/<stamp>`."""
    location, _, stamp = name.partition("/")
    return root / SESSIONS_DIR / location / stamp


@dataclass(frozen=True)
class BenchmarkFolder:
    """A benchmark read from disk: its validated spec and the paths and loaders of its sessions."""

    root: Path
    spec: BenchmarkSpec
    _files: dict[str, SessionFiles] = field(repr=False, compare=False)

    @property
    def spec_path(self) -> Path:
        return self.root / BENCHMARK_FILE

    @property
    def sessions(self) -> tuple[SessionSpec, ...]:
        return self.spec.sessions

    def session(self, name: str) -> SessionSpec:
        return self.spec.session(name)

    def track(self, name: str) -> TrackSpec:
        return self.spec.track(name)

    def track_sessions(self, track: TrackSpec | str) -> tuple[str, ...]:
        resolved = self.spec.track(track) if isinstance(track, str) else track
        return self.spec.track_sessions(resolved)

    def files(self, name: str) -> SessionFiles:
        try:
            return self._files[name]
        except KeyError:
            raise UnknownSession(f"{self.spec_path}: no session {name!r}") from None

    def has_groundtruth(self, name: str) -> bool:
        return self.files(name).groundtruth is not None

    # ---- loaders ---------------------------------------------------------------------------------

    def groundtruth(self, name: str) -> Trajectory:
        """Lidar reference camera poses `T_WL_C` at image times (N poses)."""
        path = self.files(name).groundtruth
        if path is None:
            session = self.session(name)
            why = "the session has no lidar reference" if not session.groundtruth else "hidden in this copy"
            raise HiddenGroundTruth(
                f"{session_dir(self.root, name) / GROUNDTRUTH_FILE}: no ground truth ({why})"
            )
        return _read_trajectory(path)

    def odometry(self, name: str) -> Trajectory:
        """Wheel-odometry camera poses `T_C(t0)C` at image times (public input of every method)."""
        return _read_trajectory(self.files(name).odometry)

    def image_timestamps(self, name: str) -> IntArray:
        """(N,) int64 ns image times, strictly increasing."""
        from app.scoring.formats import read_timestamps

        path = self.files(name).image_timestamps
        try:
            stamps: IntArray = read_timestamps(path)
        except ScoringError as exc:
            raise InvalidBenchmarkFile(str(path), str(exc)) from None
        return stamps

    def calibration(self, name: str) -> CalibrationSpec:
        return load_calibration(self.files(name).calibration)

    # ---- deep check ------------------------------------------------------------------------------

    def validate(self, *, at_image_times: bool = False) -> None:
        """Parse every file; check trajectories overlap the image stream in time.

        With `at_image_times` (true of generated benchmarks) every odometry and ground-truth pose
        must be stamped exactly at an image time; imported lidar references need not be.
        """
        for session in self.spec.sessions:
            self.calibration(session.name)
            stamps = self.image_timestamps(session.name)
            files = self.files(session.name)
            if stamps.shape[0] < 2:
                raise InvalidBenchmarkFile(str(files.image_timestamps), "fewer than 2 image timestamps")
            checks = [(files.odometry, self.odometry(session.name))]
            if files.groundtruth is not None:
                checks.append((files.groundtruth, self.groundtruth(session.name)))
            for path, traj in checks:
                if at_image_times:
                    _check_at_image_times(path, traj, stamps)
                elif traj.t_ns[-1] < stamps[0] or traj.t_ns[0] > stamps[-1]:
                    raise InvalidBenchmarkFile(
                        str(path), "its time range does not overlap the image timestamps (wrong unit?)"
                    )


def _check_at_image_times(path: Path, traj: Trajectory, stamps: IntArray) -> None:
    missing = np.setdiff1d(traj.t_ns, stamps, assume_unique=True)
    if missing.size:
        row = int(np.searchsorted(traj.t_ns, missing[0])) + 1
        raise InvalidBenchmarkFile(
            str(path), f"pose {row} at t = {missing[0]} ns is not an image time ({missing.size} such poses)"
        )


def _read_trajectory(path: Path) -> Trajectory:
    from app.scoring.formats import read_trajectory

    try:
        traj: Trajectory = read_trajectory(path, "tum")
    except ScoringError as exc:
        message = str(exc)
        raise InvalidBenchmarkFile(str(path), message.removeprefix(f"{path}: ")) from None
    except OSError as exc:
        raise InvalidBenchmarkFile(str(path), f"cannot be read ({exc.strerror})") from None
    return traj


def read_benchmark(directory: Path | str) -> BenchmarkFolder:
    """Read and validate `directory/benchmark.yaml`; check every required session file exists.

    Ground truth is required for every session with `groundtruth: true`, except test-split sessions
    of a participant's copy (`public_copy: true`), where it is absent by design.
    """
    root = Path(directory)
    if not root.is_dir():
        raise BenchmarkError(f"{root}: not a benchmark folder (no such directory)")
    spec_path = root / BENCHMARK_FILE
    if not spec_path.is_file():
        raise MissingBenchmarkFile(str(spec_path), "every benchmark folder has one")
    spec = load_benchmark_spec(spec_path)
    files: dict[str, SessionFiles] = {}
    for session in spec.sessions:
        directory_ = session_dir(root, session.name)
        hidden = spec.public_copy and session.split is Split.TEST
        gt_path = directory_ / GROUNDTRUTH_FILE
        entry = SessionFiles(
            directory=directory_,
            calibration=directory_ / CALIBRATION_FILE,
            image_timestamps=directory_ / IMAGE_TIMESTAMPS_FILE,
            odometry=directory_ / ODOMETRY_FILE,
            groundtruth=gt_path if session.groundtruth and not hidden else None,
            imu=directory_ / IMU_FILE if (directory_ / IMU_FILE).is_file() else None,
        )
        why = f"session {session.name} of {spec_path}"
        for path in (entry.calibration, entry.image_timestamps, entry.odometry):
            if not path.is_file():
                raise MissingBenchmarkFile(str(path), why)
        if entry.groundtruth is not None and not entry.groundtruth.is_file():
            raise MissingBenchmarkFile(str(entry.groundtruth), f"{why} declares groundtruth: true")
        if hidden and gt_path.exists():
            raise BenchmarkError(
                f"{gt_path}: a public copy must not hold test-split ground truth (session {session.name})"
            )
        files[session.name] = entry
    return BenchmarkFolder(root=root, spec=spec, _files=files)
