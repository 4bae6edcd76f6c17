"""The DRIVE-like generator: plan, determinism, physical plausibility, and its baselines scored."""

from __future__ import annotations

import json
import zipfile
from collections import Counter
from datetime import UTC
from pathlib import Path

import numpy as np
import pytest

from app.benchmarks.errors import BenchmarkError
from app.benchmarks.folder import BenchmarkFolder
from app.benchmarks.generate import generate_benchmark, plan_benchmark, simulate_session
from app.benchmarks.generate.calibration import WHEELS, nominal_T_VC
from app.benchmarks.generate.floorplan import build_floor_plan
from app.benchmarks.generate.generator import _ROUTE, _rng
from app.benchmarks.generate.motion import simulate_motion
from app.benchmarks.generate.odometry import EncoderLog, integrate_wheel_odometry
from app.benchmarks.generate.presets import KNOWN_SESSIONS, TABLE_I
from app.benchmarks.naming import filename_to_session
from app.benchmarks.spec import Role, Split, TrackKind
from app.scoring.evaluation import evaluate_trajectory, pool_evaluations
from app.scoring.formats import parse_trajectory
from app.scoring.options import Alignment, EvaluationOptions
from app.scoring.placerec import evaluate_place_recognition
from app.scoring.trajectory import Trajectory
from tests.benchmarks.conftest import DEMO_SEED as SEED


def _archive(path: Path) -> dict[str, str]:
    with zipfile.ZipFile(path) as zf:
        return {filename_to_session(n): zf.read(n).decode() for n in zf.namelist()}


def _all_bytes(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_demo_generates_a_valid_benchmark_of_three_locations(demo: BenchmarkFolder) -> None:
    demo.validate(at_image_times=True)
    spec = demo.spec
    assert [loc.name for loc in spec.locations] == ["B2_F1", "B6_B1", "lvdi_F1"]
    assert len(spec.sessions) == 15
    for location in ("B2_F1", "B6_B1", "lvdi_F1"):
        sessions = spec.sessions_of(location)
        roles = Counter((s.role, s.split) for s in sessions)
        assert roles == {
            (Role.MAPPING, Split.TRAIN): 1,
            (Role.TEST, Split.TRAIN): 1,
            (Role.TEST, Split.TEST): 3,
        }
        assert all(150.0 < (s.length_m or 0) < 500.0 for s in sessions)
    kinds = [t.kind for t in spec.tracks]
    assert kinds == [TrackKind.ODOMETRY, TrackKind.MAPPING, TrackKind.PLACE_RECOGNITION]
    assert len(spec.placerec_pairs(spec.track("place-recognition"))) == 9
    assert spec.source is not None and (spec.source.preset, spec.source.seed) == ("demo", SEED)


def test_images_are_at_10_hz_and_ground_truth_at_image_times(demo: BenchmarkFolder) -> None:
    name = demo.spec.sessions[0].name
    stamps = demo.image_timestamps(name)
    step = np.diff(stamps)
    assert abs(float(np.median(step)) - 1e8) < 1e6  # 100 ms ± 1 ms
    assert step.min() > 9.7e7 and step.max() < 1.03e8
    gt = demo.groundtruth(name)
    np.testing.assert_array_equal(gt.t_ns, stamps)
    # Host-clock epochs of the local (UTC+8) start time in the session name.
    start = demo.session(name).start_time
    epoch_s = start.replace(tzinfo=UTC).timestamp() - 8 * 3600
    assert 0.0 <= stamps[0] / 1e9 - epoch_s < 1.0


def test_same_seed_gives_byte_identical_output(demo: BenchmarkFolder, tmp_path: Path) -> None:
    again = tmp_path / "again"
    generate_benchmark(again, "demo", SEED)
    first, second = _all_bytes(demo.root), _all_bytes(again)
    assert sorted(first) == sorted(second)
    different = [name for name in first if first[name] != second[name]]
    assert different == []


def test_different_seeds_give_different_sessions() -> None:
    plan = plan_benchmark("demo", 1)
    session = plan.sessions[0]
    location = next(loc for loc in plan.locations if loc.name == session.location)
    sims = []
    for seed in (1, 2):
        floor = build_floor_plan(location.shape, _rng(seed, location.name, _ROUTE))
        sims.append(simulate_session(session, floor, seed))
    assert len(sims[0].t_ns) != len(sims[1].t_ns) or not np.array_equal(sims[0].t_ns, sims[1].t_ns)
    n = min(len(sims[0].T_FC), len(sims[1].T_FC))
    assert np.abs(sims[0].T_FC[:n, :3, 3] - sims[1].T_FC[:n, :3, 3]).max() > 1.0


def test_output_folder_must_be_new_or_empty(demo: BenchmarkFolder) -> None:
    with pytest.raises(BenchmarkError, match="output folder is not empty"):
        generate_benchmark(demo.root, "demo", SEED)


def test_unknown_preset_is_a_benchmark_error(tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match="unknown preset 'kitti'"):
        generate_benchmark(tmp_path / "x", "kitti", 0)


def test_motion_is_a_delivery_robot_at_about_one_metre_per_second() -> None:
    plan = plan_benchmark("paper", 0)
    # Table III's longest session: 3671 m in 7412 s, so about half of it is spent standing.
    session = next(s for s in plan.sessions if s.name == "B6_B1/2018-09-07_14-22-04")
    location = next(loc for loc in plan.locations if loc.name == "B6_B1")
    rng = np.random.default_rng(3)
    from app.benchmarks.generate.floorplan import plan_route

    floor = build_floor_plan(location.shape, rng)
    route = plan_route(floor, session.length_m, rng)
    motion = simulate_motion(route, session.duration_s, rng)
    moving = motion.v > 0.05
    assert motion.v.max() <= 1.3 * 1.001  # cruise cap (per-segment length rescaling adds < 0.1 %)
    assert 0.75 < float(motion.v[moving].mean()) < 1.1
    stationary = float(np.mean((motion.v == 0.0) & (motion.omega == 0.0)))
    assert 0.3 < stationary < 0.6  # stops fill the time the route does not need
    assert np.abs(motion.omega).max() > 0.8  # sharp turns in place
    assert abs(motion.duration_s - session.duration_s) < 2.0
    # Arcs cut corners, so the driven length is a little under the route's.
    assert 0.97 * session.length_m < motion.length_m <= session.length_m + 1e-6
    # The path follows the corridors: every true position is within 1.5 m of a corridor.
    nodes, edges = floor.nodes, floor.edges
    a, b = nodes[edges[:, 0]], nodes[edges[:, 1]]
    p = np.stack([motion.x, motion.y], axis=1)[::50]
    ab = b - a
    t = np.clip(np.einsum("mek,ek->me", p[:, None, :] - a[None], ab) / np.einsum("ek,ek->e", ab, ab), 0, 1)
    closest = a[None] + t[..., None] * ab[None]
    assert np.linalg.norm(p[:, None, :] - closest, axis=2).min(axis=1).max() < 1.5


def test_differential_drive_integration_of_exact_ticks() -> None:
    metres_per_tick = 2 * np.pi * WHEELS.wheel_radius_m / WHEELS.ticks_per_revolution
    # 2 m straight, then a quarter turn in place (each wheel travels b/2 · π/2).
    straight = round(2.0 / metres_per_tick)
    turn = round((np.pi / 2) * WHEELS.wheel_base_m / 2 / metres_per_tick)
    left = np.array([0, straight, straight - turn], dtype=np.int64)
    right = np.array([0, straight, straight + turn], dtype=np.int64)
    log = EncoderLog(t_s=np.array([0.0, 2.0, 3.0]), left=left, right=right)
    x, y, theta = integrate_wheel_odometry(log, WHEELS)
    quarter = 2 * turn * metres_per_tick / WHEELS.wheel_base_m
    assert abs(quarter - np.pi / 2) < 1e-3  # one tick is 0.15 mm
    np.testing.assert_allclose(x, [0.0, straight * metres_per_tick, straight * metres_per_tick], atol=1e-12)
    np.testing.assert_allclose(y, [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(theta, [0.0, 0.0, quarter], atol=1e-12)


def _score(demo: BenchmarkFolder, track_name: str) -> dict[str, dict[str, object]]:
    track = demo.track(track_name)
    results = {}
    for archive in sorted((demo.root / "baselines" / track_name).glob("*.zip")):
        meta = json.loads(archive.with_suffix(".json").read_text())
        files = _archive(archive)
        assert sorted(files) == sorted(demo.track_sessions(track))
        options = track.evaluation_options(monocular=bool(meta["monocular"]))
        evals = [
            evaluate_trajectory(demo.groundtruth(s), parse_trajectory(files[s], "tum", source=s), options)
            for s in demo.track_sessions(track)
        ]
        results[meta["method"]] = pool_evaluations(evals)
    return results


def test_odometry_baselines_rank_slam_then_vio_then_wheel_odometry(demo: BenchmarkFolder) -> None:
    pooled = _score(demo, "odometry")
    t_err = {method: p["drift"]["t_err_pct"] for method, p in pooled.items()}  # type: ignore[index]
    assert t_err["slam-loop-closed"] < t_err["vio-drifting"] < t_err["wheel-odometry"]
    # Wheel odometry drifts a few percent of the distance travelled.
    assert 1.0 < t_err["wheel-odometry"] < 5.0
    assert t_err["slam-loop-closed"] < 1.0


def test_mapping_baselines_rank_slam_first_on_ate(demo: BenchmarkFolder) -> None:
    pooled = _score(demo, "mapping")
    ate = {method: p["ate"]["rmse_mean"] for method, p in pooled.items()}  # type: ignore[index]
    assert ate["slam-loop-closed"] < ate["vio-drifting"] < ate["wheel-odometry"]
    assert ate["slam-loop-closed"] < 0.5


def test_place_recognizer_localizes_in_the_mapping_frame_and_fails_at_dusk(demo: BenchmarkFolder) -> None:
    track = demo.track("place-recognition")
    files = _archive(demo.root / "baselines" / "place-recognition" / "place-recognizer.zip")
    per_m = {}
    for _mapping, test in demo.spec.placerec_pairs(track):
        loc = parse_trajectory(files[test], "tum", source=test) if files[test].count("\n") > 1 else None
        if loc is None:
            per_m[test] = 0.0
            continue
        result = evaluate_place_recognition(demo.groundtruth(test), loc, track.placerec_options())
        per_m[test] = result.n_tp_per_m
        assert result.n_fp <= 0.05 * result.n_p + 1
    daytime = [v for k, v in per_m.items() if k != "B2_F1/2018-11-22_17-33-32"]
    assert 0.2 < float(np.mean(daytime)) < 1.0  # Table III's range of N_tp / L
    assert per_m["B2_F1/2018-11-22_17-33-32"] < 0.1 * per_m["B2_F1/2018-11-19_15-12-44"]


def test_localizations_are_in_the_mapping_sessions_ground_truth_frame(demo: BenchmarkFolder) -> None:
    from scipy.spatial import cKDTree

    files = _archive(demo.root / "baselines" / "place-recognition" / "place-recognizer.zip")
    test = "B6_B1/2018-09-17_14-20-09"
    mapping = demo.spec.mapping_session("B6_B1")
    assert mapping is not None
    loc = parse_trajectory(files[test], "tum", source=test)
    # Localizations happen within 2 m of the mapping run, so in G = the mapping session's W_L
    # almost all lie within 2 m (+ noise) of its ground-truth path ...
    distance, _ = cKDTree(demo.groundtruth(mapping.name).positions[:, :2]).query(loc.positions[:, :2])
    assert np.mean(distance < 2.3) > 0.95
    # ... while in the test session's own lidar frame they would be far off.
    gt = demo.groundtruth(test)
    at = np.searchsorted(gt.t_ns, loc.t_ns)
    assert np.array_equal(gt.t_ns[at], loc.t_ns)  # localizations are stamped at image times
    assert float(np.median(np.linalg.norm(gt.positions[at] - loc.positions, axis=1))) > 2.0


def test_wheel_odometry_drifts_and_ground_truth_does_not() -> None:
    plan = plan_benchmark("demo", SEED)
    session = next(s for s in plan.sessions if s.name == "B6_B1/2018-12-05_10-51-59")
    location = next(loc for loc in plan.locations if loc.name == session.location)
    floor = build_floor_plan(location.shape, _rng(SEED, location.name, _ROUTE))
    sim = simulate_session(session, floor, SEED)
    truth = Trajectory.from_poses(sim.t_ns, sim.T_WL_F[None] @ sim.T_FC)
    gt = Trajectory.from_poses(sim.t_ns, sim.groundtruth)
    wheel = Trajectory.from_poses(sim.t_ns, nominal_T_VC()[None] @ sim.odometry)
    gt_eval = evaluate_trajectory(truth, gt, EvaluationOptions(align=Alignment.NONE))
    wheel_eval = evaluate_trajectory(truth, wheel, EvaluationOptions())
    # Lidar-like: ~5 cm, well under 1°.
    assert 0.02 < gt_eval.ate_trans.rmse < 0.08
    assert gt_eval.ate_rot_deg.max < 1.0
    longest = {p.length_m: p for p in gt_eval.drift.per_length}[200.0]
    assert longest.t_err_pct < 0.1
    assert 1.0 < wheel_eval.drift.t_err_pct < 5.0
    # Odometry starts at the identity (T_C(t0)C(t0)) and is planar in V.
    first = Trajectory.from_poses(sim.t_ns[:1], sim.odometry[:1])
    np.testing.assert_allclose(first.positions, 0.0, atol=1e-12)
    in_v = nominal_T_VC()[None] @ sim.odometry @ np.linalg.inv(nominal_T_VC())[None]
    np.testing.assert_allclose(in_v[:, 2, 3], 0.0, atol=1e-9)
    np.testing.assert_allclose(in_v[:, 2, 2], 1.0, atol=1e-12)


def test_paper_plan_matches_table_i() -> None:
    plan = plan_benchmark("paper", 0)
    assert [loc.name for loc in plan.locations] == list(TABLE_I)
    assert len(plan.sessions) == 74
    assert sum(s.groundtruth for s in plan.sessions) == 64
    for location, (total, with_lidar, first, last) in TABLE_I.items():
        sessions = [s for s in plan.sessions if s.location == location]
        assert len(sessions) == total
        assert sum(s.groundtruth for s in sessions) == with_lidar
        days = sorted(s.start_time.strftime("%Y-%m-%d") for s in sessions)
        assert (days[0], days[-1]) == (first, last), location
        assert sum(s.role is Role.MAPPING for s in sessions) == (1 if with_lidar >= 2 else 0)
    names = {s.name for s in plan.sessions}
    for location, known in KNOWN_SESSIONS.items():
        assert {f"{location}/{stamp}" for stamp, _, _ in known} <= names
    mapping = {s.location: s.name for s in plan.sessions if s.role is Role.MAPPING}
    assert mapping["B2_F1"] == "B2_F1/2018-09-28_15-54-50"
    assert mapping["B6_B1"] == "B6_B1/2018-08-02_18-42-03"
    lengths = [s.length_m for s in plan.sessions]
    assert min(lengths) == 40.0 and 3600.0 < max(lengths) <= 3700.0
    assert max(s.duration_s for s in plan.sessions) == 7412.40  # ≈ 2 h (Table III)
    table_iii = next(s for s in plan.sessions if s.name == "B6_B1/2018-09-07_14-22-04")
    assert (table_iii.length_m, table_iii.duration_s) == (3671.08, 7412.40)


def test_paper_plan_is_deterministic_and_depends_on_the_seed() -> None:
    assert plan_benchmark("paper", 5) == plan_benchmark("paper", 5)
    assert plan_benchmark("paper", 5) != plan_benchmark("paper", 6)
