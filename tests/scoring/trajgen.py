"""Generated trajectories for the scorer tests: a smooth ground-robot path and a noisy, drifting,
rigidly displaced estimate with jittered timestamps (deterministic for a seed)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from app.scoring.trajectory import Trajectory

T0_NS = 1_403_636_579_763_555_527


def ground_truth(n: int = 1500, seed: int = 0, rate_hz: float = 10.0, z_wobble: float = 0.2) -> Trajectory:
    """Planar-ish path at ~1 m/s with turns, small roll/pitch, exact int ns times (not round)."""
    rng = np.random.default_rng(seed)
    dt_ns = rng.integers(int(0.8e9 / rate_hz), int(1.2e9 / rate_hz), n)
    t_ns = T0_NS + np.cumsum(dt_ns)
    yaw = np.cumsum(rng.normal(0.0, 0.06, n))
    step = 1.0 / rate_hz
    x = np.cumsum(np.cos(yaw) * step)
    y = np.cumsum(np.sin(yaw) * step)
    z = z_wobble * np.sin(np.arange(n) / 40.0)
    rpy = np.stack([0.03 * rng.normal(size=n), 0.03 * rng.normal(size=n), yaw], axis=1)
    q = Rotation.from_euler("xyz", rpy).as_quat()
    return Trajectory.create(t_ns, np.stack([x, y, z], axis=1), q)


def estimate_of(
    ref: Trajectory,
    seed: int = 1,
    *,
    scale: float = 1.0,
    noise_m: float = 0.05,
    noise_rad: float = 0.01,
    jitter_ns: int = 3_000_000,
    displacement: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (0.1, -0.2, 0.8),
        (3.0, -2.0, 1.0),
    ),
    drop_every: int = 0,
) -> Trajectory:
    """Noisy estimate: p' = scale R0 (p + noise) + t0 and R' = R0 R (noise), times jittered.

    `drop_every` > 0 removes every k-th pose (so the estimate has fewer poses than the reference).
    """
    rng = np.random.default_rng(seed)
    n = len(ref)
    R0 = Rotation.from_rotvec(displacement[0])
    t0 = np.asarray(displacement[1])
    positions = scale * R0.apply(ref.positions + rng.normal(0.0, noise_m, (n, 3))) + t0
    rot = R0 * Rotation.from_quat(ref.quat_xyzw) * Rotation.from_rotvec(rng.normal(0.0, noise_rad, (n, 3)))
    t_ns = ref.t_ns + rng.integers(-jitter_ns, jitter_ns + 1, n)
    keep = np.ones(n, dtype=bool)
    if drop_every:
        keep[::drop_every] = False
    return Trajectory.create(t_ns[keep], positions[keep], rot.as_quat()[keep])
