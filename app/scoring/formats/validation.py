"""Validation shared by both readers: times, quaternions, rotations; the `Trajectory` built."""

from __future__ import annotations

import numpy as np

from app.scoring.formats.exact import _decimal_tokens_to_int
from app.scoring.formats.layout import (
    MAX_MEDIAN_STEP_S,
    QUAT_NORM_TOLERANCE,
    ROTATION_ORTHONORMAL_TOLERANCE,
    DuplicateStamps,
    _Layout,
    _Problem,
    _Table,
)
from app.scoring.trajectory import Trajectory
from app.scoring.types import FloatArray, IntArray


def _check_times(t_ns: IntArray, layout: _Layout, *, allow_repeats: bool = False) -> None:
    """Strictly increasing (non-decreasing when `allow_repeats`), in the unit the format says."""
    if t_ns.size >= 2:
        step = np.diff(t_ns)
        bad = np.flatnonzero(step < 0 if allow_repeats else step <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            kind = "duplicate" if step[i - 1] == 0 else "decreasing"
            raise _Problem(f"{kind} timestamp: timestamps must be strictly increasing", row=i)
    if allow_repeats:
        t_ns = np.unique(t_ns)  # the unit check looks at distinct stamps
    if t_ns.size >= 2:
        median_step = float(np.median(np.diff(t_ns)))
        if layout.time_digits == 9 and median_step > MAX_MEDIAN_STEP_S * 1e9:
            raise _Problem(
                f"timestamps look like microseconds or nanoseconds (median step {median_step / 1e9:g} s); "
                f"{layout.name} expects seconds",
                row=1,
            )
        if layout.time_digits == 0 and median_step < 1_000:
            raise _Problem(
                f"timestamps look like seconds (median step {median_step:g} ns); "
                f"{layout.name} expects integer nanoseconds",
                row=1,
            )
        if layout.time_digits == 3 and median_step < 1_000:
            raise _Problem(
                f"timestamps look like seconds (median step {median_step / 1000:g} us); "
                f"{layout.name} expects microseconds",
                row=1,
            )


def _normalised_quaternions(q: FloatArray) -> FloatArray:
    norm = np.sqrt(np.einsum("ij,ij->i", q, q))
    bad = np.flatnonzero(~(np.abs(norm - 1.0) <= QUAT_NORM_TOLERANCE))
    if bad.size:
        i = int(bad[0])
        if norm[i] == 0.0:
            raise _Problem("zero quaternion", row=i)
        raise _Problem(f"quaternion norm {norm[i]:.6g} is not within {QUAT_NORM_TOLERANCE:g} of 1", row=i)
    return q / norm[:, None]


def _kitti_rotations(values: FloatArray) -> FloatArray:
    from app.scoring.geometry import matrix_to_quat

    R = values.reshape(-1, 3, 4)[:, :, :3]
    gram = np.einsum("nki,nkj->nij", R, R) - np.eye(3)
    err = np.abs(gram).reshape(-1, 9).max(axis=1)
    det = np.linalg.det(R)
    bad = np.flatnonzero(~(err <= ROTATION_ORTHONORMAL_TOLERANCE) | ~(det > 0.0))
    if bad.size:
        i = int(bad[0])
        what = (
            "a reflection (det < 0)" if det[i] <= 0 and err[i] <= 1e-3 else f"not orthonormal ({err[i]:.3g})"
        )
        raise _Problem(f"rotation part is {what}", row=i)
    # Nearest rotation through the quaternion (scipy uses Shepperd / Markley): exact for clean input.
    return matrix_to_quat(R)


def _build(
    table: _Table,
    layout: _Layout,
    times_ns: IntArray | None,
    duplicates: DuplicateStamps = DuplicateStamps.ERROR,
) -> Trajectory:
    values = table.values
    n = values.shape[0]
    data_cols = values[:, 1:] if layout.time_digits is not None else values
    finite = np.isfinite(data_cols).all(axis=1)
    if not finite.all():
        raise _Problem("NaN or infinite value", row=int(np.flatnonzero(~finite)[0]))
    if layout.time_digits is None:
        if times_ns is None:
            raise _Problem(
                "KITTI files carry no timestamps: give a times file (--times / --ref-times / --est-times) "
                "or the session's image timestamps"
            )
        times = np.asarray(times_ns, dtype=np.int64)
        if n > times.shape[0]:
            raise _Problem(
                f"{n} poses but only {times.shape[0]} timestamps: row i must be image i", row=times.shape[0]
            )
        t_ns = times[:n]
        positions = values[:, list(layout.position_cols)]
        quat = _kitti_rotations(values)
    else:
        if table.t_ns is not None:
            t_ns = table.t_ns
        else:
            assert table.time_tokens is not None
            t_ns = _decimal_tokens_to_int(table.time_tokens, layout.time_digits, layout.time_unit)
        positions = values[:, list(layout.position_cols)]
        quat = _normalised_quaternions(values[:, list(layout.quat_cols_xyzw)])
    _check_times(t_ns, layout, allow_repeats=duplicates is not DuplicateStamps.ERROR)
    if duplicates is not DuplicateStamps.ERROR and t_ns.size >= 2:
        # stamps are non-decreasing here, so repeats are adjacent: keep the first or last of each run
        same = t_ns[1:] == t_ns[:-1]
        if bool(same.any()):
            keep = np.ones(t_ns.size, dtype=bool)
            if duplicates is DuplicateStamps.KEEP_FIRST:
                keep[1:] = ~same
            else:
                keep[:-1] = ~same
            t_ns, positions, quat = t_ns[keep], positions[keep], quat[keep]
    return Trajectory.create(t_ns, positions, quat)


def _line_of(problem: _Problem, table: _Table | None) -> int | None:
    if problem.line is not None:
        return problem.line
    if problem.row is None or table is None or table.lines is None:
        return None
    return int(table.lines[problem.row]) if problem.row < len(table.lines) else None
