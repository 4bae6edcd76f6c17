"""DRIVE pose files (`*_T_Wl_C.txt` lidar reference, `*_T_Cp0_C.txt` encoder reference) → Trajectory.

Rows `time x y z qx qy qz qw`, separated by spaces or commas; `#` comments and one header line are
skipped. The quaternion order and the time unit are detected from the values; times are converted
to int64 ns exactly (decimal arithmetic, never through float).
"""

from __future__ import annotations

import itertools
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from app.benchmarks.errors import ImportFailed
from app.scoring.errors import ScoringError
from app.scoring.formats import parse_trajectory
from app.scoring.trajectory import Trajectory

_UNITS_NS = {"s": 10**9, "ms": 10**6, "us": 10**3, "ns": 1}


def detect_time_unit(values: list[Decimal]) -> str:
    """'s', 'ms', 'us' or 'ns' from timestamps (epoch magnitude, else the step of a 10–40 Hz stream)."""
    first = abs(values[0])
    if first >= Decimal("1e17"):
        return "ns"
    if first >= Decimal("1e14"):
        return "us"
    if first >= Decimal("1e11"):
        return "ms"
    if first >= Decimal("1e8"):
        return "s"
    steps = sorted(b - a for a, b in itertools.pairwise(values) if b > a)
    if not steps:
        return "s"
    step = steps[len(steps) // 2]
    if step < 5:
        return "s"
    if step < 5000:
        return "ms"
    if step < 5_000_000:
        return "us"
    return "ns"


def detect_quaternion_order(path: Path, quats: list[list[str]]) -> str:
    """'xyzw' (TUM, as the DRIVE site documents) or 'wxyz' (the authors' internal format).

    The files hold camera poses in a gravity-aligned world (W_L, Cp(t0)) of a planar robot, so in
    the right reading the pseudo-camera's z axis, R_WC · R_C_Cp · e_z, points up; in the wrong one
    it does not. The reading with the larger median up-component wins if it is clearly up.
    """
    from app.scoring.geometry import R_C_CP, quat_to_matrix

    try:
        q = np.array(quats[:: max(len(quats) // 500, 1)], dtype=np.float64)
    except ValueError:
        raise ImportFailed(f"{path}: quaternion columns are not numbers") from None
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    usable = (norm[:, 0] > 0.0) & np.all(np.isfinite(q), axis=1)  # the scorer reports the others
    if not np.any(usable):
        raise ImportFailed(f"{path}: no usable quaternion")
    q = q[usable] / norm[usable]
    readings = {"xyzw": q, "wxyz": q[:, [1, 2, 3, 0]]}
    up = {k: float(np.median((quat_to_matrix(v) @ R_C_CP)[:, 2, 2])) for k, v in readings.items()}
    best = max(up, key=lambda k: up[k])
    if up[best] < np.cos(np.radians(30.0)):
        raise ImportFailed(
            f"{path}: cannot tell the quaternion order: in neither reading (qx qy qz qw or qw qx qy qz) "
            "does the pseudo-camera's z axis point up"
        )
    return best


def _is_number(token: str) -> bool:
    try:
        Decimal(token)
    except InvalidOperation:
        return False
    return True


def read_pose_file(path: Path) -> Trajectory:
    """Rows `time x y z qx qy qz qw` (space/comma separated) → Trajectory with exact ns times."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ImportFailed(f"{path}: cannot be read ({exc})") from None
    rows: list[tuple[int, list[str]]] = []
    for number, raw_line in enumerate(text.splitlines(), start=1):
        tokens = raw_line.split("#", 1)[0].replace(",", " ").split()
        if not tokens:
            continue
        if not rows and not _is_number(tokens[0]):
            continue  # a header line such as "time,x,y,z,qx,qy,qz,qw"
        if len(tokens) != 8:
            raise ImportFailed(
                f"{path}: line {number}: expected 8 columns 'time x y z qx qy qz qw', found {len(tokens)}"
            )
        rows.append((number, tokens))
    if len(rows) < 2:
        raise ImportFailed(f"{path}: fewer than 2 poses")
    try:
        times = [Decimal(tokens[0]) for _, tokens in rows]
    except InvalidOperation:
        bad = next(n for n, t in rows if not _is_number(t[0]))
        raise ImportFailed(f"{path}: line {bad}: time is not a number") from None
    unit = detect_time_unit(times)
    scale = _UNITS_NS[unit]
    order = detect_quaternion_order(path, [tokens[4:] for _, tokens in rows])
    lines = [""] * (rows[-1][0])
    for (number, tokens), t in zip(rows, times, strict=True):
        ns = t * scale
        if ns != ns.to_integral_value():
            ns = ns.quantize(Decimal(1))  # finer than 1 ns cannot be represented; round
        whole, frac = divmod(int(ns), 10**9)
        quat = tokens[4:] if order == "xyzw" else [*tokens[5:], tokens[4]]
        lines[number - 1] = f"{whole}.{frac:09d} " + " ".join(tokens[1:4] + quat)
    try:
        traj: Trajectory = parse_trajectory("\n".join(lines) + "\n", "tum", source=str(path))
    except ScoringError as exc:
        raise ImportFailed(str(exc).replace("seconds", f"{unit} (detected)", 1)) from None
    return traj


# --------------------------------------------------------------------------------------------------
# Bags
