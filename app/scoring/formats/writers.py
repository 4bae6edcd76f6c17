"""Writing trajectory and timestamp files exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from app.scoring.formats.layout import TrajectoryFormat, as_format
from app.scoring.trajectory import Trajectory
from app.scoring.types import IntArray


def _ns_to_decimal(t_ns: IntArray, digits: int) -> list[str]:
    """int64 ns -> exact decimal strings in units of 10^digits ns (9: seconds, 3: us, 0: ns)."""
    if digits == 0:
        return [str(t) for t in t_ns.tolist()]
    scale = 10**digits
    out = []
    for t in t_ns.tolist():
        sign = "-" if t < 0 else ""
        whole, frac = divmod(abs(t), scale)
        out.append(f"{sign}{whole}.{frac:0{digits}d}")
    return out


def format_trajectory(traj: Trajectory, fmt: TrajectoryFormat | str = "tum") -> str:
    """Text of `traj` in `fmt`: exact timestamps, shortest round-trip (repr) floats.

    KITTI output holds no timestamps (write them separately with `format_timestamps`).
    """
    f = as_format(fmt)
    p = traj.positions.tolist()
    q = traj.quat_xyzw.tolist()
    lines: list[str] = []
    if f is TrajectoryFormat.KITTI:
        from app.scoring.geometry import quat_to_matrix

        R = quat_to_matrix(traj.quat_xyzw) if len(traj) else np.zeros((0, 3, 3))
        M = np.concatenate([R, traj.positions[:, :, None]], axis=2).reshape(-1, 12).tolist()
        lines = [" ".join(repr(v) for v in row) for row in M]
    elif f is TrajectoryFormat.TUM:
        stamps = _ns_to_decimal(traj.t_ns, 9)
        lines = [
            f"{t} {x!r} {y!r} {z!r} {qx!r} {qy!r} {qz!r} {qw!r}"
            for t, (x, y, z), (qx, qy, qz, qw) in zip(stamps, p, q, strict=True)
        ]
    elif f is TrajectoryFormat.EUROC:
        stamps = _ns_to_decimal(traj.t_ns, 0)
        lines = ["#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w [],q_x [],q_y [],q_z []"]
        lines += [
            f"{t},{x!r},{y!r},{z!r},{qw!r},{qx!r},{qy!r},{qz!r}"
            for t, (x, y, z), (qx, qy, qz, qw) in zip(stamps, p, q, strict=True)
        ]
    else:
        stamps = _ns_to_decimal(traj.t_ns, 3)
        lines = [
            f"{t} {x!r} {y!r} {z!r} {qw!r} {qx!r} {qy!r} {qz!r}"
            for t, (x, y, z), (qx, qy, qz, qw) in zip(stamps, p, q, strict=True)
        ]
    return "\n".join(lines) + "\n"


def format_timestamps(t_ns: NDArray[np.integer], unit: str = "s") -> str:
    """One stamp per line, exact: `unit` "s" (decimal seconds) or "ns" (integers)."""
    digits = 9 if unit == "s" else 0
    return "\n".join(_ns_to_decimal(np.asarray(t_ns, dtype=np.int64), digits)) + "\n"


def write_trajectory(path: str | Path, traj: Trajectory, fmt: TrajectoryFormat | str = "tum") -> None:
    Path(path).write_text(format_trajectory(traj, fmt), encoding="utf-8")
