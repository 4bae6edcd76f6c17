"""Writes the two example trajectories that the README's first command evaluates.

    .venv/bin/python examples/make_examples.py        # rewrites examples/*.txt (deterministic)

groundtruth.txt: a DRIVE-like indoor run in TUM format (t x y z qx qy qz qw, camera poses T_WC,
z up): two laps of a 20 m x 8 m corridor loop at ~1 m/s, 10 Hz, with a 3 s stop, the camera 1 m
above the floor and looking forward.
estimate.txt: an odometry estimate of the same run: heading drifts by 0.4 deg/min, the distance
scale is 1 % long, 1 cm of noise, timestamps 0..4 ms off the ground-truth ones, a few dropped
poses, and an arbitrary start frame (as a VIO's world frame would be).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from app.scoring.formats import write_trajectory
from app.scoring.geometry import R_C_CP
from app.scoring.trajectory import Trajectory

HERE = Path(__file__).resolve().parent
T0_NS = 1_556_000_000_000_000_000  # 2019-04-23, as DRIVE sessions
RATE_HZ = 10.0


def corridor_loop(
    laps: int = 2, length_m: float = 20.0, width_m: float = 8.0, radius_m: float = 1.5
) -> np.ndarray:
    """Planar path (x, y, yaw) sampled every 0.1 m around a rounded rectangle."""
    straight = [length_m - 2 * radius_m, width_m - 2 * radius_m] * 2
    xs, ys, yaws = [0.0], [0.0], [0.0]
    step = 0.1
    for _ in range(laps):
        for k, run in enumerate(straight):
            heading = k * np.pi / 2
            for _ in range(round(run / step)):
                xs.append(xs[-1] + step * np.cos(heading))
                ys.append(ys[-1] + step * np.sin(heading))
                yaws.append(heading)
            arc = round((np.pi / 2) * radius_m / step)
            for a in range(1, arc + 1):
                h = heading + (np.pi / 2) * a / arc
                xs.append(xs[-1] + step * np.cos(h))
                ys.append(ys[-1] + step * np.sin(h))
                yaws.append(h)
    return np.stack([xs, ys, np.unwrap(yaws)], axis=1)


def camera_quaternions(yaw: np.ndarray) -> np.ndarray:
    """(N,) vehicle yaw -> (N, 4) camera orientations (x right, y down, z forward), xyzw."""
    c, s = np.cos(yaw), np.sin(yaw)
    R_WV = np.zeros((yaw.size, 3, 3))
    R_WV[:, 0, 0], R_WV[:, 0, 1], R_WV[:, 1, 0], R_WV[:, 1, 1], R_WV[:, 2, 2] = c, -s, s, c, 1.0
    R_WC = R_WV @ R_C_CP.T  # camera = pseudo-camera (x fwd, y left, z up) seen in C
    from app.scoring.geometry import matrix_to_quat

    return matrix_to_quat(R_WC)


def make() -> tuple[Trajectory, Trajectory]:
    rng = np.random.default_rng(2019)
    path = corridor_loop()
    # ~1 m/s: one 0.1 m sample per frame, with a 3 s stop after the first corner
    stop_at = 200
    path = np.concatenate(
        [path[:stop_at], np.repeat(path[stop_at : stop_at + 1], 30, axis=0), path[stop_at:]]
    )
    n = path.shape[0]
    t_ns = T0_NS + np.round(np.arange(n) * 1e9 / RATE_HZ).astype(np.int64)
    positions = np.stack([path[:, 0], path[:, 1], np.full(n, 1.0)], axis=1)
    gt = Trajectory.create(t_ns, positions, camera_quaternions(path[:, 2]))

    # Odometry: integrate the true increments with a 1 % scale error and a slow heading drift.
    minutes = (t_ns - t_ns[0]) / 60e9
    yaw_err = np.radians(0.4) * minutes
    steps = np.diff(positions[:, :2], axis=0) * 1.01
    c, s = np.cos(yaw_err[1:]), np.sin(yaw_err[1:])
    steps = np.stack([c * steps[:, 0] - s * steps[:, 1], s * steps[:, 0] + c * steps[:, 1]], axis=1)
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)]) + rng.normal(0.0, 0.01, (n, 2))
    start_yaw, start_xy = 0.7, np.array([3.0, -2.0])
    c0, s0 = np.cos(start_yaw), np.sin(start_yaw)
    xy = xy @ np.array([[c0, s0], [-s0, c0]]) + start_xy
    est_positions = np.stack([xy[:, 0], xy[:, 1], np.full(n, 0.0) + rng.normal(0.0, 0.01, n)], axis=1)
    est_quat = camera_quaternions(path[:, 2] + yaw_err + start_yaw + rng.normal(0.0, 0.002, n))
    est_t = t_ns + rng.integers(0, 4_000_000, n)
    keep = np.ones(n, dtype=bool)
    keep[rng.choice(n, 12, replace=False)] = False
    est = Trajectory.create(est_t[keep], est_positions[keep], est_quat[keep])
    return gt, est


def main() -> None:
    gt, est = make()
    write_trajectory(HERE / "groundtruth.txt", gt, "tum")
    write_trajectory(HERE / "estimate.txt", est, "tum")
    print(
        f"wrote {HERE / 'groundtruth.txt'} ({len(gt)} poses) and {HERE / 'estimate.txt'} ({len(est)} poses)"
    )


if __name__ == "__main__":
    main()
