"""The trajectory value every scorer function takes: timed camera poses `T_WC`.

Arrays (N = number of poses):
- `t_ns`      (N,)   int64 nanoseconds, strictly increasing
- `positions` (N, 3) float64 metres, camera origin in the world frame
- `quat_xyzw` (N, 4) float64 unit Hamilton quaternions, scalar last (TUM order)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.scoring.geometry import quat_to_matrix, se3_from_rt
from app.scoring.types import (
    FloatArray,
    IndexArray,
    Poses,
    Positions,
    Quaternions,
    Rotations,
    TimesNs,
)

# Re-exported for code that still imports the aliases from here (the other branches' copies of
# formats.py and the CLI); new code imports them from app.scoring.types.
from app.scoring.types import IntArray as IntArray

NS_PER_S = 1_000_000_000


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Immutable timed poses. Construct through `Trajectory.create` to validate shapes."""

    t_ns: TimesNs
    positions: Positions
    quat_xyzw: Quaternions

    @classmethod
    def create(
        cls, t_ns: NDArray[np.integer], positions: NDArray[np.floating], quat_xyzw: NDArray[np.floating]
    ) -> Trajectory:
        t = np.ascontiguousarray(t_ns, dtype=np.int64)
        p = np.ascontiguousarray(positions, dtype=np.float64)
        q = np.ascontiguousarray(quat_xyzw, dtype=np.float64)
        n = t.shape[0]
        if t.ndim != 1 or p.shape != (n, 3) or q.shape != (n, 4):
            raise ValueError(f"inconsistent trajectory shapes: t {t.shape}, p {p.shape}, q {q.shape}")
        for array in (t, p, q):
            array.setflags(write=False)
        return cls(t_ns=t, positions=p, quat_xyzw=q)

    @classmethod
    def empty(cls) -> Trajectory:
        """A trajectory with no pose."""
        return cls.create(np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 4)))

    @classmethod
    def from_poses(cls, t_ns: NDArray[np.integer], poses: Poses) -> Trajectory:
        """From (N, 4, 4) homogeneous matrices."""
        from scipy.spatial.transform import Rotation

        q = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
        return cls.create(t_ns, poses[:, :3, 3], q)

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def t_s(self) -> FloatArray:
        """Seconds as float64 (for display and time differences, never for matching)."""
        return self.t_ns.astype(np.float64) / NS_PER_S

    def rotations(self) -> Rotations:
        """(N, 3, 3) rotation matrices R_WC."""
        return quat_to_matrix(self.quat_xyzw)

    def poses(self) -> Poses:
        """(N, 4, 4) homogeneous transforms T_WC."""
        return se3_from_rt(self.rotations(), self.positions)

    def subset(self, index: IndexArray) -> Trajectory:
        return Trajectory.create(self.t_ns[index], self.positions[index], self.quat_xyzw[index])

    def path_length_m(self) -> float:
        """Sum of distances between consecutive positions."""
        if len(self) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())
