"""`drivebench dataset generate`: write a DRIVE-like benchmark folder with baseline submissions.

Per location: a floor plan (`floorplan`). Per session: a route of the planned length, the robot's
motion (`motion`), image times at 10 Hz, true camera poses `T_FC = T_FV · T_VC` (with a little
roll/pitch vibration on rough floors), the lidar reference `T_WL_C` in the session's own lidar map
frame W_L (a planar frame near the start pose, as a 2-D lidar SLAM sets it) and wheel odometry
`T_C(t0)C` from simulated encoders (`odometry`). Then baselines for every track (`baselines`).
A session's `length_m` in benchmark.yaml is the path length of the true camera trajectory at
image times; the lidar reference's errors are smooth in space (`odometry.lidar_groundtruth`), so
groundtruth.txt has the same path length to ~0.5 % and stands still when the robot does.

Determinism: every random stream is `numpy.random.default_rng([seed, crc32(name), stream])`, keyed
by the location or session name, so a session does not change when others are added, and the
written files (exact ns stamps, repr floats, zips with fixed dates) are byte-identical per seed.

Image timestamps are host-clock epochs: the session's local start time (China, UTC+8) plus a
random sub-second offset, then 100 ms steps with 0.3 ms jitter.
"""

from __future__ import annotations

import shutil
import zlib
from dataclasses import dataclass
from datetime import UTC, timedelta
from pathlib import Path

import numpy as np

from app.benchmarks.baselines import (
    PLACE_RECOGNIZER,
    SLAM_LOOP_CLOSED,
    TRAJECTORY_BASELINES,
    VIO_DRIFTING,
    WHEEL_ODOMETRY,
    BaselineMethod,
    baseline_archives,
    drifting_vio,
    lighting_factor,
    loop_closed_slam,
    place_recognizer,
)
from app.benchmarks.errors import BenchmarkError
from app.benchmarks.folder import (
    GROUNDTRUTH_FILE,
    IMAGE_TIMESTAMPS_FILE,
    ODOMETRY_FILE,
    session_dir,
)
from app.benchmarks.generate.calibration import WHEELS, nominal_calibration, nominal_T_VC
from app.benchmarks.generate.floorplan import FloorPlan, build_floor_plan, plan_route
from app.benchmarks.generate.motion import interpolate_planar, simulate_motion
from app.benchmarks.generate.odometry import (
    gauss_markov,
    lidar_groundtruth,
    lidar_progress,
    planar_to_se3,
    progress_activity,
    simulate_encoders,
    small_rotations,
    wheel_odometry_camera_poses,
)
from app.benchmarks.generate.presets import BenchmarkPlan, SessionPlan, plan_benchmark
from app.benchmarks.spec import (
    BENCHMARK_FILE,
    CALIBRATION_FILE,
    DEFAULT_ALIGNMENT,
    DEFAULT_RANK_BY,
    BenchmarkSpec,
    LocationSpec,
    Role,
    SessionSpec,
    SourceSpec,
    TrackKind,
    TrackSpec,
    dump_yaml_model,
)
from app.scoring.formats import format_timestamps, format_trajectory
from app.scoring.geometry import se3_inverse
from app.scoring.trajectory import Trajectory
from app.scoring.types import FloatArray, IntArray

GENERATOR_VERSION = "2"  # 2: smooth, progress-indexed lidar ground-truth errors; no rocking at rest
IMAGE_RATE_HZ = 10.0
LOCAL_UTC_OFFSET = timedelta(hours=8)
BASELINES_DIR = "baselines"

# Random stream ids.
_ROUTE, _MOTION, _ENCODERS, _GROUNDTRUTH, _FRAMES, _IMAGES, _VIO, _SLAM, _PLACEREC = range(9)


def _rng(seed: int, name: str, stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(name.encode("utf-8")), stream])


@dataclass(frozen=True, eq=False)
class SimulatedSession:
    """A session's simulated data: image times, true camera poses in the floor frame F, outputs."""

    plan: SessionPlan
    t_ns: IntArray  # (N,) image times
    T_FC: FloatArray  # (N, 4, 4) true camera poses in F
    T_WL_F: FloatArray  # (4, 4) the floor frame in the session's lidar map frame
    groundtruth: FloatArray  # (N, 4, 4) T_WL_C (lidar reference, with its errors)
    odometry: FloatArray  # (N, 4, 4) T_C(t0)C (wheel odometry)


@dataclass(frozen=True)
class GenerationReport:
    root: Path
    sessions: int
    images: int
    length_m: float
    duration_s: float
    baselines: tuple[Path, ...]


def simulate_session(plan: SessionPlan, floor: FloorPlan, seed: int) -> SimulatedSession:
    """Simulate one session (deterministic for `seed` and the session name)."""
    name = plan.name
    route = plan_route(floor, plan.length_m, _rng(seed, name, _ROUTE), coverage=plan.role is Role.MAPPING)
    motion = simulate_motion(route, plan.duration_s, _rng(seed, name, _MOTION))
    rng_img = _rng(seed, name, _IMAGES)
    count = int(np.floor(motion.duration_s * IMAGE_RATE_HZ)) + 1
    tau = np.arange(count) / IMAGE_RATE_HZ + np.clip(rng_img.normal(0.0, 3e-4, count), -1e-3, 1e-3)
    tau = np.clip(tau, 0.0, motion.duration_s)
    epoch = plan.start_time - LOCAL_UTC_OFFSET
    t0_ns = int(epoch.replace(tzinfo=UTC).timestamp()) * 1_000_000_000 + int(rng_img.integers(0, 999_000_000))
    t_ns = t0_ns + np.round(tau * 1e9).astype(np.int64)
    tau = (t_ns - t0_ns) / 1e9
    x, y, theta = interpolate_planar(motion, tau)
    progress = lidar_progress(motion, tau)
    # Rough floors rock the moving robot a little (≈0.15° roll/pitch, 0.5 s correlation); at rest
    # it stands still (the rocking fades with the progress rate).
    activity = progress_activity(progress, IMAGE_RATE_HZ)
    vibration = np.radians(gauss_markov(rng_img, count, 0.15, 5.0, 2)) * activity[:, None]
    T_FV = planar_to_se3(x, y, theta)
    T_FV[:, :3, :3] = T_FV[:, :3, :3] @ small_rotations(vibration[:, 0], vibration[:, 1], np.zeros(count))
    T_VC = nominal_T_VC()
    T_FC = T_FV @ T_VC[None]
    rng_frames = _rng(seed, name, _FRAMES)
    start = planar_to_se3(
        x[:1] + rng_frames.normal(0.0, 0.5, 1),
        y[:1] + rng_frames.normal(0.0, 0.5, 1),
        theta[:1] + np.radians(rng_frames.normal(0.0, 3.0, 1)),
    )[0]
    T_WL_F = se3_inverse(start[None])[0]
    groundtruth = lidar_groundtruth(
        T_WL_F[None] @ T_FC, progress, IMAGE_RATE_HZ, _rng(seed, name, _GROUNDTRUTH)
    )
    log = simulate_encoders(motion, WHEELS, _rng(seed, name, _ENCODERS))
    odometry = wheel_odometry_camera_poses(log, WHEELS, T_VC, tau)
    return SimulatedSession(plan, t_ns, T_FC, T_WL_F, groundtruth, odometry)


def _tum(t_ns: IntArray, poses: FloatArray) -> str:
    text: str = format_trajectory(Trajectory.from_poses(t_ns, poses), "tum")
    return text


def _benchmark_spec(plan: BenchmarkPlan, facts: dict[str, tuple[float, float]]) -> BenchmarkSpec:
    sessions = tuple(
        SessionSpec(
            name=s.name,
            location=s.location,
            split=s.split,
            role=s.role,
            start_time=s.start_time,
            groundtruth=s.groundtruth,
            groundtruth_in_plots=s.groundtruth_in_plots,
            length_m=facts[s.name][0],
            duration_s=facts[s.name][1],
        )
        for s in plan.sessions
    )
    tracks = (
        TrackSpec(
            name="odometry",
            kind=TrackKind.ODOMETRY,
            alignment=DEFAULT_ALIGNMENT[TrackKind.ODOMETRY],
            rank_by=DEFAULT_RANK_BY[TrackKind.ODOMETRY],
            title="Odometry (VO / VIO / wheel-inertial)",
            description="Every test session; 4-DOF (posyaw) alignment; ranked by pooled drift t_err.",
        ),
        TrackSpec(
            name="mapping",
            kind=TrackKind.MAPPING,
            alignment=DEFAULT_ALIGNMENT[TrackKind.MAPPING],
            rank_by=DEFAULT_RANK_BY[TrackKind.MAPPING],
            title="Mapping (SLAM)",
            description="Every test session; SE(3) alignment (Sim(3) for monocular methods); "
            "ranked by mean ATE.",
        ),
        TrackSpec(
            name="place-recognition",
            kind=TrackKind.PLACE_RECOGNITION,
            alignment=DEFAULT_ALIGNMENT[TrackKind.PLACE_RECOGNITION],
            rank_by=DEFAULT_RANK_BY[TrackKind.PLACE_RECOGNITION],
            title="Metric place recognition",
            description="Every (mapping, test) pair of a location; localizations in the mapping session's "
            "frame G; ranked by pooled N_tp / L.",
        ),
    )
    return BenchmarkSpec(
        name=plan.name,
        version="1",
        description=plan.description,
        source=SourceSpec(
            kind="generated", preset=plan.preset, seed=plan.seed, generator_version=GENERATOR_VERSION
        ),
        locations=tuple(LocationSpec(name=loc.name, description=loc.description) for loc in plan.locations),
        sessions=sessions,
        tracks=tracks,
    )


def generate_benchmark(out: Path | str, preset: str = "demo", seed: int = 0) -> GenerationReport:
    """Write the `preset` benchmark for `seed` into the folder `out` (must be empty or absent)."""
    root = Path(out)
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise BenchmarkError(f"{root}: output folder is not empty (choose a new folder)")
    try:
        plan = plan_benchmark(preset, seed)
    except ValueError as exc:
        raise BenchmarkError(str(exc)) from None
    root.mkdir(parents=True, exist_ok=True)
    try:
        return _write_benchmark(root, plan, seed)
    except BaseException:
        shutil.rmtree(root, ignore_errors=True)  # no half-written benchmark (it was empty before)
        raise


def _write_benchmark(root: Path, plan: BenchmarkPlan, seed: int) -> GenerationReport:
    calibration_text = dump_yaml_model(nominal_calibration())
    T_VC = nominal_T_VC()
    floors = {loc.name: build_floor_plan(loc.shape, _rng(seed, loc.name, _ROUTE)) for loc in plan.locations}
    daylight = {loc.name: loc.daylight for loc in plan.locations}
    # The spec decides which sessions each track scores; build it once with placeholder facts to
    # know the tracks, then again with the measured lengths and durations.
    draft = _benchmark_spec(plan, {s.name: (0.0, 0.0) for s in plan.sessions})
    track_sessions = {t.name: set(draft.track_sessions(t)) for t in draft.tracks}
    entries: list[tuple[str, BaselineMethod]] = []
    for track in draft.tracks:
        methods = (PLACE_RECOGNIZER,) if track.kind is TrackKind.PLACE_RECOGNITION else TRAJECTORY_BASELINES
        entries += [(track.name, m) for m in methods]
    facts: dict[str, tuple[float, float]] = {}
    images = 0
    # Mapping sessions first: the place recognizer localizes against them. Everything else is
    # written in benchmark order, so archive members follow the order of the tracks' sessions.
    mapping = {
        s.location: simulate_session(s, floors[s.location], seed)
        for s in plan.sessions
        if s.role is Role.MAPPING
    }
    with baseline_archives(root / BASELINES_DIR, entries) as writers:
        for s in plan.sessions:
            cached = mapping.get(s.location)
            sim = cached if cached is not None and cached.plan.name == s.name else None
            if sim is None:
                sim = simulate_session(s, floors[s.location], seed)
            directory = session_dir(root, s.name)
            directory.mkdir(parents=True, exist_ok=True)
            (directory / CALIBRATION_FILE).write_text(calibration_text, encoding="utf-8")
            (directory / IMAGE_TIMESTAMPS_FILE).write_text(format_timestamps(sim.t_ns, "s"), encoding="utf-8")
            (directory / ODOMETRY_FILE).write_text(_tum(sim.t_ns, sim.odometry), encoding="utf-8")
            if s.groundtruth:
                (directory / GROUNDTRUTH_FILE).write_text(_tum(sim.t_ns, sim.groundtruth), encoding="utf-8")
            # length_m: path length of the TRUE camera trajectory at image times (the reference path
            # without its errors); groundtruth.txt's own path length is within ~0.5 % of it, and both
            # within a few % of the planned route length (Table III's L for the named sessions).
            length = float(np.linalg.norm(np.diff(sim.T_FC[:, :3, 3], axis=0), axis=1).sum())
            facts[s.name] = (round(length, 2), round((int(sim.t_ns[-1]) - int(sim.t_ns[0])) / 1e9, 3))
            images += len(sim.t_ns)
            scored_by = [track for track, names in track_sessions.items() if s.name in names]
            if not scored_by:
                continue
            texts = _baseline_texts(sim, s, T_VC, seed, mapping, floors, daylight)
            for (track_name, method_name), writer in writers.items():
                if track_name in scored_by:
                    writer.add(s.name, texts[method_name])
    spec = _benchmark_spec(plan, facts)
    (root / BENCHMARK_FILE).write_text(dump_yaml_model(spec), encoding="utf-8")
    return GenerationReport(
        root=root,
        sessions=len(plan.sessions),
        images=images,
        length_m=float(sum(f[0] for f in facts.values())),
        duration_s=float(sum(f[1] for f in facts.values())),
        baselines=tuple(root / BASELINES_DIR / t / f"{m.name}.zip" for t, m in entries),
    )


def _baseline_texts(
    sim: SimulatedSession,
    s: SessionPlan,
    T_VC: FloatArray,
    seed: int,
    mapping: dict[str, SimulatedSession],
    floors: dict[str, FloorPlan],
    daylight: dict[str, float],
) -> dict[str, str]:
    """TUM text of each baseline method for one session."""
    out: dict[str, str] = {}
    out[WHEEL_ODOMETRY.name] = _tum(sim.t_ns, T_VC[None] @ sim.odometry)
    t_s = (sim.t_ns - sim.t_ns[0]) / 1e9
    keep, vio = drifting_vio(t_s, sim.T_FC, _rng(seed, s.name, _VIO))
    out[VIO_DRIFTING.name] = _tum(sim.t_ns[keep], vio)
    out[SLAM_LOOP_CLOSED.name] = _tum(sim.t_ns, loop_closed_slam(sim.T_FC, _rng(seed, s.name, _SLAM)))
    reference = mapping.get(s.location)
    if reference is not None and reference.plan.name != s.name:
        factor = lighting_factor(s.start_time, reference.plan.start_time, daylight[s.location])
        chosen, loc = place_recognizer(
            sim.T_FC,
            reference.T_FC,
            reference.T_WL_F,
            factor,
            floors[s.location].spacing_m,
            zlib.crc32(s.location.encode("utf-8")) ^ seed,
            _rng(seed, s.name, _PLACEREC),
        )
        header = f"# {PLACE_RECOGNIZER.name}: T_GC of 1 Hz queries, G = frame of {reference.plan.name}\n"
        out[PLACE_RECOGNIZER.name] = header + (_tum(sim.t_ns[chosen], loc) if len(chosen) else "")
    return out
