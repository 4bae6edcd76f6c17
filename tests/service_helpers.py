"""Builders shared by the service tests: a tiny benchmark folder, users, tokens, archives.

The tiny benchmark has one location with a mapping session (train) and two test sessions, 20 s at
10 Hz on a circle of radius 4 m (about 25 m of path), and the three tracks of DESIGN §5.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from app.benchmarks.naming import session_to_filename
from app.scoring.formats import format_trajectory
from app.scoring.geometry import T_C_CP
from app.scoring.trajectory import Trajectory

LOCATION = "B2_F1"
MAPPING_SESSION = "B2_F1/2018-09-28_15-54-50"
TEST_SESSIONS = ("B2_F1/2018-10-12_07-05-30", "B2_F1/2018-11-22_17-29-21")
ALL_SESSIONS = (MAPPING_SESSION, *TEST_SESSIONS)
N_FRAMES = 200
RATE_HZ = 10.0
T0_NS = 1_538_000_000_000_000_000


def _session_entry(name: str, split: str, role: str, *, shown: bool = False) -> dict[str, Any]:
    location, stamp = name.split("/")
    day, clock = stamp.split("_")
    return {
        "name": name,
        "location": location,
        "split": split,
        "role": role,
        "start_time": f"{day}T{clock.replace('-', ':')}",
        **({"groundtruth_in_plots": True} if shown else {}),
    }


def calibration() -> dict[str, Any]:
    T_VC = np.eye(4)
    T_VC[:3, :3] = T_C_CP[:3, :3].T
    T_VC[:3, 3] = [0.2, 0.0, 0.8]
    return {
        "T_VC": T_VC.tolist(),
        "T_C_Cp": T_C_CP.tolist(),
        "T_C_I": np.eye(4).tolist(),
        "camera": {
            "intrinsics": [258.0, 258.0, 318.0, 245.0],
            "distortion_coeffs": [0.0, 0.0, 0.0, 0.0],
            "resolution": [640, 480],
        },
        "imu": {
            "accelerometer_noise_density": 1.5e-3,
            "accelerometer_random_walk": 4e-4,
            "gyroscope_noise_density": 2.4e-4,
            "gyroscope_random_walk": 2.7e-5,
        },
        "wheels": {"wheel_base_m": 0.5, "wheel_radius_m": 0.1, "ticks_per_revolution": 4096, "rate_hz": 100},
    }


def image_times_ns(index: int) -> np.ndarray:
    start = T0_NS + index * 86_400 * 10**9
    return start + np.arange(N_FRAMES, dtype=np.int64) * int(1e9 / RATE_HZ)


def circle_trajectory(
    t_ns: np.ndarray, *, radius_m: float = 4.0, phase: float = 0.0, scale: float = 1.0
) -> Trajectory:
    """Camera poses T_WC on a circle (pseudo-camera x forward along the tangent, z up)."""
    s = (t_ns - t_ns[0]) / 1e9
    angle = phase + s / radius_m  # 1 m/s
    positions = np.stack(
        [radius_m * np.cos(angle), radius_m * np.sin(angle), np.full_like(angle, 0.8)], axis=1
    )
    yaw = angle + np.pi / 2
    R_WCp = np.zeros((len(s), 3, 3))
    R_WCp[:, 0, 0] = np.cos(yaw)
    R_WCp[:, 0, 1] = -np.sin(yaw)
    R_WCp[:, 1, 0] = np.sin(yaw)
    R_WCp[:, 1, 1] = np.cos(yaw)
    R_WCp[:, 2, 2] = 1.0
    poses = np.tile(np.eye(4), (len(s), 1, 1))
    poses[:, :3, :3] = R_WCp @ T_C_CP[:3, :3].T
    poses[:, :3, 3] = positions * scale
    return Trajectory.from_poses(t_ns, poses)


def write_tiny_benchmark(
    root: Path,
    *,
    gt_phase: float = 0.0,
    rules: dict[str, Any] | None = None,
    place_recognition: dict[str, Any] | None = None,
    shown: tuple[str, ...] = (),
) -> Path:
    """A valid benchmark folder at `root`; `gt_phase` changes the ground truth (a new GT version);
    `place_recognition` sets the place-recognition track's protocol (e.g. its reference); the test
    sessions in `shown` have `groundtruth_in_plots` (the others' ground truth is hidden)."""
    spec = {
        "name": "tiny",
        "version": "1",
        "locations": [{"name": LOCATION}],
        "sessions": [
            _session_entry(MAPPING_SESSION, "train", "mapping"),
            *(_session_entry(name, "test", "test", shown=name in shown) for name in TEST_SESSIONS),
        ],
        "tracks": [
            {"name": "odometry", "kind": "odometry"},
            {"name": "mapping", "kind": "mapping"},
            {
                "name": "place-recognition",
                "kind": "place-recognition",
                **({"place_recognition": place_recognition} if place_recognition else {}),
            },
        ],
        "rules": rules
        or {"max_per_day": 50, "max_per_month": 100, "min_gap_s": 0.0, "max_rejected_per_day": 20},
    }
    root.mkdir(parents=True, exist_ok=True)
    (root / "benchmark.yaml").write_text(yaml.safe_dump(spec, sort_keys=False), encoding="utf-8")
    for index, name in enumerate(ALL_SESSIONS):
        location, stamp = name.split("/")
        folder = root / "sessions" / location / stamp
        folder.mkdir(parents=True, exist_ok=True)
        t_ns = image_times_ns(index)
        (folder / "calibration.yaml").write_text(yaml.safe_dump(calibration()), encoding="utf-8")
        (folder / "image_timestamps.txt").write_text("".join(f"{t}\n" for t in t_ns), encoding="utf-8")
        gt = groundtruth(index, gt_phase)
        (folder / "groundtruth.txt").write_text(format_trajectory(gt, "tum"), encoding="utf-8")
        # Wheel odometry as DESIGN §3.2 stores it, T_C(t0)C: the z-up circle is its pose in the
        # pseudo-camera frame at t0 (T_Cp0_C, as the authors' files), moved into C(t0) by T_C_Cp.
        odo = circle_trajectory(t_ns, phase=0.0, scale=1.02)
        odo_c0 = Trajectory.from_poses(t_ns, T_C_CP @ odo.poses())
        (folder / "odometry.txt").write_text(format_trajectory(odo_c0, "tum"), encoding="utf-8")
    return root


def groundtruth(index: int, gt_phase: float = 0.0) -> Trajectory:
    return circle_trajectory(image_times_ns(index), phase=gt_phase + 0.1 * index)


def estimate_text(index: int, *, scale: float = 1.01, fmt: str = "tum") -> str:
    """A plausible estimate for session `index` (a slightly scaled ground truth) in `fmt`."""
    return format_trajectory(circle_trajectory(image_times_ns(index), phase=0.1 * index, scale=scale), fmt)


def zip_archive(members: dict[str, str | bytes], *, compression: int = zipfile.ZIP_DEFLATED) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=compression) as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    return buffer.getvalue()


def trajectory_archive(sessions: tuple[str, ...] = TEST_SESSIONS, *, scale: float = 1.01) -> bytes:
    return zip_archive(
        {session_to_filename(name): estimate_text(ALL_SESSIONS.index(name), scale=scale) for name in sessions}
    )


def load_tiny(db: Any, root: Path, **kwargs: Any) -> None:
    """Write and load the tiny benchmark (committed)."""
    from app.benchmarks.folder import read_benchmark
    from app.benchmarks.service import load_benchmark

    load_benchmark(db, read_benchmark(write_tiny_benchmark(root, **kwargs)))
    db.commit()


def make_user(db: Any, name: str = "alice", *, admin: bool = False) -> Any:
    from app.accounts.service import create_user

    user = create_user(db, name, f"{name}@example.org", "password-123", admin=admin)
    db.commit()
    return user


def submit(
    db: Any,
    user: Any,
    content: bytes,
    *,
    track: str = "odometry",
    method: str = "m1",
    fmt: str = "tum",
    filename: str = "results.zip",
    settings: Any = None,
    **form: Any,
) -> Any:
    """Create a submission through the service (committed) and return it."""
    from app.core.queue import TaskBuffer
    from app.core.settings import Settings
    from app.submissions.schemas import SubmissionCreate
    from app.submissions.service import create_submission

    tasks = TaskBuffer()
    created = create_submission(
        db,
        tasks,
        settings or Settings(),
        user,
        SubmissionCreate(track=track, method_name=method, format=fmt, **form),
        io.BytesIO(content),
        filename,
    )
    db.commit()
    assert tasks.pending == [("scoring.score_submission", [created.submission.id])]
    return created.submission


def token_for(db: Any, user: Any) -> dict[str, str]:
    """Authorization header with a fresh API token of `user` (committed)."""
    from app.accounts.service import create_token

    created = create_token(db, user, "test", lifetime_days=30)
    db.commit()
    return {"Authorization": f"Bearer {created.plaintext}"}


def queued_tasks(broker: Any, queue: str = "celery") -> list[tuple[str, list[Any]]]:
    """(task name, args) of the Celery messages waiting in Redis (kombu's JSON envelope, protocol 2)."""
    import base64
    import json

    out = []
    for raw in broker.lrange(queue, 0, -1):
        envelope = json.loads(raw)
        body = json.loads(base64.b64decode(envelope["body"]))
        out.append((envelope["headers"]["task"], body[0]))
    return out


def upload(
    client: Any,
    headers: dict[str, str],
    content: bytes,
    *,
    track: str = "odometry",
    method: str = "m1",
    filename: str = "results.zip",
    **fields: Any,
) -> Any:
    data = {"track": track, "method_name": method, **{k: str(v) for k, v in fields.items()}}
    return client.post(
        "/api/v1/submissions",
        headers=headers,
        data=data,
        files={"file": (filename, content, "application/zip")},
    )
