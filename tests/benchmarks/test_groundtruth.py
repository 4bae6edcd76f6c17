"""The simulated lidar reference (odometry.lidar_groundtruth): smooth errors, true length, still at rest."""

from __future__ import annotations

import numpy as np
import pytest

from app.benchmarks.folder import BenchmarkFolder
from app.benchmarks.generate import plan_benchmark, simulate_session
from app.benchmarks.generate.floorplan import build_floor_plan
from app.benchmarks.generate.generator import _ROUTE, SimulatedSession, _rng
from app.benchmarks.generate.odometry import GT_GRID_M, smooth_process
from app.benchmarks.generate.presets import KNOWN_SESSIONS
from app.scoring.geometry import rotation_angle_deg
from tests.benchmarks.conftest import DEMO_SEED


def _path_length(positions: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())


def _simulate(preset: str, seed: int, name: str) -> SimulatedSession:
    plan = plan_benchmark(preset, seed)
    session = next(s for s in plan.sessions if s.name == name)
    location = next(loc for loc in plan.locations if loc.name == session.location)
    floor = build_floor_plan(location.shape, _rng(seed, location.name, _ROUTE))
    return simulate_session(session, floor, seed)


def test_demo_ground_truth_path_length_is_the_yaml_length_within_half_a_percent(
    demo: BenchmarkFolder,
) -> None:
    # benchmark.yaml's length_m is the path length of the true camera trajectory at image times;
    # the written lidar reference must not inflate it (white per-frame noise did, by 18-45 %).
    checked = 0
    for session in demo.spec.sessions:
        if not session.groundtruth:
            continue
        assert session.length_m is not None
        ratio = demo.groundtruth(session.name).path_length_m() / session.length_m
        assert abs(ratio - 1.0) < 0.005, (session.name, ratio)
        checked += 1
    assert checked == 15


def test_ground_truth_path_length_matches_the_simulated_truth_and_table_iii() -> None:
    # Every session the paper names (Table III: B2_F1, B6_B1; Table II: joycity), seed 0.
    seed = 0
    plan = plan_benchmark("paper", seed)
    floors = {loc.name: build_floor_plan(loc.shape, _rng(seed, loc.name, _ROUTE)) for loc in plan.locations}
    named = {f"{loc}/{stamp}": length for loc, known in KNOWN_SESSIONS.items() for stamp, length, _ in known}
    sessions = [s for s in plan.sessions if s.name in named]
    assert len(sessions) == 45
    for session in sessions:
        sim = simulate_session(session, floors[session.location], seed)
        truth = _path_length(sim.T_FC[:, :3, 3])
        reference = _path_length(sim.groundtruth[:, :3, 3])
        assert abs(reference / truth - 1.0) < 0.005, session.name
        # Arcs cut corners (shorter), the camera 0.26 m ahead of the axle sweeps turns in place
        # (longer): within a few percent of the paper's L.
        assert abs(reference / named[session.name] - 1.0) < 0.03, session.name


def test_ground_truth_stands_still_while_the_robot_does() -> None:
    sim = _simulate("demo", DEMO_SEED, "B2_F1/2018-10-12_07-05-30")
    truth = (sim.T_WL_F[None] @ sim.T_FC)[:, :3, 3]
    gt = sim.groundtruth[:, :3, 3]
    still = np.all(np.diff(truth, axis=0) == 0.0, axis=1)  # no rocking at rest either
    assert still.mean() > 0.05  # the session has stationary periods
    step = np.linalg.norm(np.diff(gt, axis=0), axis=1)
    assert float(step[still].max()) < 0.0005
    assert float(step[still].mean()) < 0.0002
    # Heading at rest: white jitter fades with the progress rate, the smooth error is frozen.
    rot = rotation_angle_deg(np.linalg.inv(sim.groundtruth[:-1, :3, :3]) @ sim.groundtruth[1:, :3, :3])
    assert float(rot[still].max()) < 0.005


def test_ground_truth_error_is_smooth_with_millimetre_frame_jitter() -> None:
    sim = _simulate("paper", 0, "B2_F1/2018-09-21_14-46-46")
    truth = sim.T_WL_F[None] @ sim.T_FC
    error = sim.groundtruth[:, :3, 3] - truth[:, :3, 3]
    horizontal = np.sqrt(np.mean(np.sum(error[:, :2] ** 2, axis=1)))
    assert 0.03 < horizontal < 0.07  # ≈5 cm overall ...
    jump = np.linalg.norm(np.diff(error, axis=0), axis=1)
    assert float(np.sqrt(np.mean(jump**2))) < 0.003  # ... but only millimetres frame to frame
    assert float(np.quantile(jump, 0.999)) < 0.01
    # Correlated over seconds: the error 2 s (20 frames) later is still much the same.
    e = error[:, 0] - error[:, 0].mean()
    lag = 20
    assert float(np.dot(e[:-lag], e[lag:]) / np.dot(e, e)) > 0.6
    rot = rotation_angle_deg(np.linalg.inv(truth[:, :3, :3]) @ sim.groundtruth[:, :3, :3])
    assert float(rot.max()) < 1.0 and 0.05 < float(np.sqrt(np.mean(rot**2))) < 0.4


def test_smooth_process_has_its_std_and_equal_progress_gives_equal_values() -> None:
    rng = np.random.default_rng(11)
    progress = np.concatenate([np.linspace(0.0, 5000.0, 100_001), np.full(50, 5000.0)])
    values = smooth_process(rng, progress, 0.04, 2.5, 2)
    assert values.shape == (len(progress), 2)
    np.testing.assert_allclose(values.std(axis=0), 0.04, rtol=0.15)  # ≈ 700 correlation lengths
    np.testing.assert_array_equal(values[-50:], np.broadcast_to(values[-51], (50, 2)))
    # Increments over a grid step are a tiny fraction of σ (second order: ∝ step, not √step).
    step = np.diff(values[:100_001], axis=0)  # 0.05 m of progress = one grid step
    assert pytest.approx(0.05) == GT_GRID_M
    # First order (a random walk at small scales) would be 0.04 · √(2 · 0.05 / 2.5) = 8 mm.
    assert float(step.std()) < 0.04 * 0.05
    again = smooth_process(np.random.default_rng(11), progress, 0.04, 2.5, 2)
    np.testing.assert_array_equal(values, again)
