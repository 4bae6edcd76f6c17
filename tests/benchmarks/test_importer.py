"""`import-drive`: a raw DRIVE-style folder (pose files in several units, Kalibr yaml, a ROS1 bag
written with rosbags) round-trips into a benchmark folder."""

from __future__ import annotations

from datetime import datetime
from decimal import Decimal
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from app.benchmarks.errors import ImportFailed
from app.benchmarks.folder import read_benchmark
from app.benchmarks.generate import simulate_session
from app.benchmarks.generate.floorplan import FloorPlanShape, build_floor_plan
from app.benchmarks.generate.presets import SessionPlan
from app.benchmarks.importers import detect_time_unit, import_drive, location_of, read_pose_file
from app.benchmarks.spec import Role, Split
from app.cli import main
from app.scoring.geometry import T_C_CP
from app.scoring.trajectory import Trajectory

T_E_C0 = np.array([[0.0, -1.0, 0.0, 3.0], [1.0, 0.0, 0.0, -2.0], [0.0, 0.0, 1.0, 0.5], [0.0, 0.0, 0.0, 1.0]])
FORWARD = "-0.5 0.5 -0.5 0.5"  # qx qy qz qw of a camera looking along +x of a z-up world
A = "B2_F1/2018-09-21_14-46-46"
D = "B2_F1/2018-09-28_15-54-50"
C = "B6_B1/2018-08-03_10-00-00"


def _sim(name: str, length_m: float, seed: int) -> Any:
    location, stamp = name.split("/")
    plan = SessionPlan(
        name=name,
        location=location,
        start_time=datetime.strptime(stamp, "%Y-%m-%d_%H-%M-%S"),
        split=Split.TEST,
        role=Role.TEST,
        groundtruth=True,
        groundtruth_in_plots=False,
        length_m=length_m,
        duration_s=length_m / 0.8,
    )
    floor = build_floor_plan(FloorPlanShape(3, 2, (12.0, 9.0)), np.random.default_rng(seed))
    return simulate_session(plan, floor, seed)


def _rows(t_tokens: list[str], poses: np.ndarray, sep: str = " ") -> str:
    traj = Trajectory.from_poses(np.arange(len(poses)), poses)
    lines = [
        sep.join([t, *(repr(v) for v in p), *(repr(v) for v in q)])
        for t, p, q in zip(t_tokens, traj.positions.tolist(), traj.quat_xyzw.tolist(), strict=True)
    ]
    return "\n".join(lines) + "\n"


def _seconds(t_ns: np.ndarray) -> list[str]:
    return [f"{t // 10**9}.{t % 10**9:09d}" for t in t_ns.tolist()]


def _write_bag(path: Path, sim: Any, imu_t_ns: np.ndarray, imu: np.ndarray) -> None:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    Image, Imu = ts.types["sensor_msgs/msg/Image"], ts.types["sensor_msgs/msg/Imu"]
    Vector3, Quaternion = ts.types["geometry_msgs/msg/Vector3"], ts.types["geometry_msgs/msg/Quaternion"]
    Transform, TransformStamped = (
        ts.types["geometry_msgs/msg/Transform"],
        ts.types["geometry_msgs/msg/TransformStamped"],
    )
    TFMessage = ts.types["tf2_msgs/msg/TFMessage"]

    def header(i: int, t: int, frame: str) -> Any:
        return Header(seq=i, stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id=frame)

    tf = Trajectory.from_poses(sim.t_ns, T_E_C0[None] @ sim.odometry)
    events: list[tuple[int, int, str, Any]] = []
    for i, t in enumerate(sim.t_ns.tolist()):
        img = Image(header=header(i, t, "cam0"), height=2, width=2, encoding="mono8", is_bigendian=0, step=2,
                    data=np.zeros(4, dtype=np.uint8))  # fmt: skip
        events.append((t, 0, "sensor_msgs/msg/Image", img))
        p, q = tf.positions[i], tf.quat_xyzw[i]
        stamped = TransformStamped(
            header=header(i, t, "world"),
            child_frame_id="cam0",
            transform=Transform(
                translation=Vector3(x=p[0], y=p[1], z=p[2]),
                rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )
        events.append((t, 2, "tf2_msgs/msg/TFMessage", TFMessage(transforms=[stamped])))
    for i, (t, row) in enumerate(zip(imu_t_ns.tolist(), imu.tolist(), strict=True)):
        msg = Imu(
            header=header(i, t, "imu0"),
            orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.zeros(9),
            angular_velocity=Vector3(x=row[0], y=row[1], z=row[2]),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=Vector3(x=row[3], y=row[4], z=row[5]),
            linear_acceleration_covariance=np.zeros(9),
        )
        events.append((t, 1, "sensor_msgs/msg/Imu", msg))
    with Writer(path) as writer:
        conns = [
            writer.add_connection("/cam0/image_raw", "sensor_msgs/msg/Image", typestore=ts),
            writer.add_connection("/imu0", "sensor_msgs/msg/Imu", typestore=ts),
            writer.add_connection("/tf0", "tf2_msgs/msg/TFMessage", typestore=ts),
        ]
        for t, k, msgtype, msg in sorted(events, key=lambda e: (e[0], e[1])):
            writer.write(conns[k], t, ts.serialize_ros1(msg, msgtype))


@pytest.fixture(scope="module")
def raw(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("raw")
    sims = {A: _sim(A, 40.0, 1), D: _sim(D, 70.0, 2), C: _sim(C, 30.0, 3)}
    # Session A: lidar reference in decimal seconds, odometry only in the bag (/tf0).
    a = sims[A]
    (root / "B2_lidar_2018-09-21_14-46-46__B2_F1_T_Wl_C.txt").write_text(
        "# time x y z qx qy qz qw\n" + _rows(_seconds(a.t_ns), a.groundtruth)
    )
    imu_t = a.t_ns[0] + np.arange(0, 2000) * 5_000_000
    imu = np.random.default_rng(4).normal(0.0, 1.0, (len(imu_t), 6))
    _write_bag(root / "B2_lidar_2018-09-21_14-46-46__B2_F1.bag", a, imu_t, imu)
    # Session D (in a location folder): lidar csv in integer µs with a header; encoder in ns.
    d = sims[D]
    folder = root / "B2_F1"
    folder.mkdir()
    us = (d.t_ns // 1000).tolist()
    (folder / "lidar_2018-09-28_15-54-50_T_Wl_C.csv").write_text(
        "time,x,y,z,qx,qy,qz,qw\n" + _rows([str(t) for t in us], d.groundtruth, sep=",")
    )
    T_Cp0_C = np.linalg.inv(T_C_CP)[None] @ d.odometry
    (folder / "2018-09-28_15-54-50_T_Cp0_C.txt").write_text(_rows([str(t) for t in d.t_ns.tolist()], T_Cp0_C))
    # Session C: encoder reference only (no lidar): a train session without ground truth.
    c = sims[C]
    (root / "B6_B1").mkdir()
    (root / "B6_B1" / "2018-08-03_10-00-00_T_Cp0_C.txt").write_text(
        _rows(_seconds(c.t_ns), np.linalg.inv(T_C_CP)[None] @ c.odometry)
    )
    camchain = {
        "cam0": {
            "camera_model": "pinhole",
            "distortion_model": "equidistant",
            "intrinsics": [252.1, 252.3, 320.5, 241.0],
            "distortion_coeffs": [0.01, 0.02, -0.02, 0.005],
            "resolution": [640, 480],
            "T_cam_imu": [[1.0, 0.0, 0.0, 0.01], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, -0.002], [0, 0, 0, 1]],
            "timeshift_cam_imu": 0.0021,
            "rostopic": "/cam0/image_raw",
        }
    }
    (root / "B2_F1_camchain.yaml").write_text(yaml.safe_dump(camchain))
    imu_yaml = {
        "accelerometer_noise_density": 0.0015,
        "accelerometer_random_walk": 0.0004,
        "gyroscope_noise_density": 0.00024,
        "gyroscope_random_walk": 0.000027,
        "update_rate": 200.0,
    }
    (root / "imu.yaml").write_text(yaml.safe_dump(imu_yaml))
    (root / "README.txt").write_text("ignored: not a session file")
    out = tmp_path_factory.mktemp("imported") / "bench"
    report = import_drive(root, out)
    return {"root": root, "out": out, "report": report, "sims": sims, "imu_t": imu_t, "imu": imu}


def test_import_names_sessions_and_assigns_roles(raw: dict[str, Any]) -> None:
    bench = read_benchmark(raw["out"])
    bench.validate()
    spec = bench.spec
    assert [loc.name for loc in spec.locations] == ["B2_F1", "B6_B1"]
    assert [s.name for s in spec.sessions] == [A, D, C]
    roles = {s.name: (s.split, s.role, s.groundtruth) for s in spec.sessions}
    assert roles[D] == (Split.TRAIN, Role.MAPPING, True)  # the paper's B2_F1 mapping session
    assert roles[A] == (Split.TEST, Role.TEST, True)
    assert roles[C] == (Split.TRAIN, Role.TEST, False)
    assert [t.name for t in spec.tracks] == ["odometry", "mapping", "place-recognition"]
    assert spec.placerec_pairs(spec.track("place-recognition")) == ((D, A),)
    assert spec.source is not None and spec.source.kind == "drive-import"
    assert raw["report"].sessions == 3 and raw["report"].locations == 2


def test_ground_truth_round_trips_with_detected_units(raw: dict[str, Any]) -> None:
    bench = read_benchmark(raw["out"])
    for name, expected_t in ((A, raw["sims"][A].t_ns), (D, raw["sims"][D].t_ns // 1000 * 1000)):
        gt = bench.groundtruth(name)
        np.testing.assert_array_equal(gt.t_ns, expected_t)
        np.testing.assert_allclose(gt.poses(), raw["sims"][name].groundtruth, atol=1e-12)


def test_odometry_comes_from_the_encoder_file_or_the_bags_tf0(raw: dict[str, Any]) -> None:
    bench = read_benchmark(raw["out"])
    for name in (A, D, C):
        odometry = bench.odometry(name)
        np.testing.assert_array_equal(odometry.t_ns, raw["sims"][name].t_ns)
        np.testing.assert_allclose(odometry.poses(), raw["sims"][name].odometry, atol=1e-9)


def test_image_timestamps_and_imu_come_from_the_bag(raw: dict[str, Any]) -> None:
    bench = read_benchmark(raw["out"])
    np.testing.assert_array_equal(bench.image_timestamps(A), raw["sims"][A].t_ns)
    imu_path = bench.files(A).imu
    assert imu_path is not None and bench.files(D).imu is None
    rows = [line.split() for line in imu_path.read_text().splitlines() if not line.startswith("#")]
    stamps = [int(Decimal(r[0]) * 10**9) for r in rows]
    assert stamps == raw["imu_t"].tolist()
    np.testing.assert_array_equal(np.array([[float(v) for v in r[1:]] for r in rows]), raw["imu"])


def test_calibration_from_kalibr_files_with_nominal_gaps_reported(raw: dict[str, Any]) -> None:
    bench = read_benchmark(raw["out"])
    calib = bench.calibration(A)
    assert calib.camera.intrinsics == (252.1, 252.3, 320.5, 241.0)
    assert calib.time_shift_cam_imu_s == 0.0021
    assert calib.matrix("T_C_I")[0, 3] == 0.01
    assert calib.imu.gyroscope_noise_density == 0.00024
    # B6_B1 has no camchain: nominal camera, but the location-less imu.yaml applies.
    other = bench.calibration(C)
    assert (
        other.camera.intrinsics != calib.camera.intrinsics and other.imu.accelerometer_noise_density == 0.0015
    )
    warnings = raw["report"].warnings
    assert any(
        w.startswith(f"session {A}: ") and "no T_VC; using the nominal CAD extrinsics" in w for w in warnings
    )
    assert any(w.startswith(f"session {C}: ") and "no camera intrinsics" in w for w in warnings)


def test_cli_import_drive_prints_a_summary_and_warnings(
    raw: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "again"
    assert main(["dataset", "import-drive", str(raw["root"]), str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out == f"wrote {out}: 3 sessions of 2 locations\n"
    assert "warning: session B2_F1/2018-09-21_14-46-46: " in captured.err
    assert (out / "benchmark.yaml").read_bytes() == (raw["out"] / "benchmark.yaml").read_bytes()


@pytest.mark.parametrize(
    ("values", "unit"),
    [
        (["1537512406.1", "1537512406.2"], "s"),
        (["1537512406100", "1537512406200"], "ms"),
        (["1537512406100000", "1537512406200000"], "us"),
        (["1537512406100000000", "1537512406200000000"], "ns"),
        (["0.0", "0.1", "0.2"], "s"),
        (["0", "100000", "200000"], "us"),
        (["0", "100000000", "200000000"], "ns"),
    ],
)
def test_time_unit_is_detected_from_magnitude_or_step(values: list[str], unit: str) -> None:
    assert detect_time_unit([Decimal(v) for v in values]) == unit


def test_pose_file_with_a_wrong_column_count_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "x_2018-09-21_14-46-46_T_Wl_C.txt"
    path.write_text("1537512406.1 0 0 0 0 0 0 1\n1537512406.2 0 0 0 0 0 1\n")
    with pytest.raises(ImportFailed, match=r"x_2018-09-21_14-46-46_T_Wl_C\.txt: line 2: expected 8 columns"):
        read_pose_file(path)


def test_pose_file_errors_from_the_scorer_name_the_line(tmp_path: Path) -> None:
    path = tmp_path / "p_T_Wl_C.txt"
    path.write_text(f"1537512406.1 0 0 0 {FORWARD}\n1537512406.2 0 0 0 0 0 0 0\n")
    with pytest.raises(ImportFailed, match=r"p_T_Wl_C\.txt:2: zero quaternion"):
        read_pose_file(path)


def test_location_comes_from_the_file_name_then_the_folders(tmp_path: Path) -> None:
    assert location_of(tmp_path / "B2_lidar_2018-09-21_14-46-46__B2_F1_T_Wl_C.txt", tmp_path) == "B2_F1"
    assert location_of(tmp_path / "joycity_F7" / "2018-09-12_15-38-08_T_Cp0_C.txt", tmp_path) == "joycity_F7"
    assert location_of(tmp_path / "B2-F1" / "lidar" / "2018-09-21_14-46-46_T_Wl_C.txt", tmp_path) == "B2_F1"
    assert location_of(tmp_path / "B2_lidar_2018-09-21_14-46-46_T_Wl_C.txt", tmp_path) is None


def test_file_without_a_location_is_refused(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    raw.mkdir()
    (raw / "B2_lidar_2018-09-21_14-46-46_T_Wl_C.txt").write_text("1537512406.1 0 0 0 0 0 0 1\n")
    with pytest.raises(ImportFailed, match="cannot tell the location"):
        import_drive(raw, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_session_without_odometry_is_refused(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    raw.mkdir()
    (raw / "B2_F1_2018-09-21_14-46-46_T_Wl_C.txt").write_text(
        f"1537512406.1 0 0 0 {FORWARD}\n1537512406.2 1 0 0 {FORWARD}\n"
    )
    with pytest.raises(ImportFailed, match=r"session B2_F1/2018-09-21_14-46-46: no wheel odometry"):
        import_drive(raw, tmp_path / "out")


def test_the_authors_internal_order_qw_first_is_recognised(raw: dict[str, Any], tmp_path: Path) -> None:
    sim = raw["sims"][D]
    traj = Trajectory.from_poses(sim.t_ns, sim.groundtruth)
    lines = [
        " ".join([str(t // 1000), *(repr(v) for v in p), repr(q[3]), repr(q[0]), repr(q[1]), repr(q[2])])
        for t, p, q in zip(sim.t_ns.tolist(), traj.positions.tolist(), traj.quat_xyzw.tolist(), strict=True)
    ]
    path = tmp_path / "pose_2018-09-28_15-54-50_T_Wl_C.txt"
    path.write_text("\n".join(lines) + "\n")
    read = read_pose_file(path)
    np.testing.assert_array_equal(read.t_ns, sim.t_ns // 1000 * 1000)
    np.testing.assert_allclose(read.poses(), sim.groundtruth, atol=1e-12)


def test_poses_that_are_not_gravity_aligned_in_either_order_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "x_T_Wl_C.txt"
    path.write_text("1537512406.1 0 0 0 0 0 0 1\n1537512406.2 1 0 0 0 0 0 1\n")  # camera z (forward) up
    with pytest.raises(ImportFailed, match="cannot tell the quaternion order"):
        read_pose_file(path)
