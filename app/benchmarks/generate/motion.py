"""A delivery robot's motion along a route: speed profile, turns, stops, and the true planar path.

The route's polyline is driven as a chain of motion segments, each with a trapezoidal profile
(ramp up, cruise, ramp down to rest):
- straights at a cruise speed around 1 m/s (0.6–1.3 m/s, acceleration 0.6 m/s²);
- corners either as arcs of 0.6–1.2 m radius at 0.5 m/s (when the corner is gentle and the
  corridors are long enough) or as sharp turns in place at up to 1.6 rad/s (the paper's "rapid
  rotation"), U-turns always in place;
- stationary periods (waiting for doors, lifts, people; deliveries) at the start, the end and at
  random places, sized so that the session lasts its target duration.
Arcs share one profile for v and ω, so each is an exact circular arc; per-segment sums of the
sampled v, ω are rescaled to the exact segment length and angle, so the sampled path follows the
corridors over kilometres. Everything is sampled at `CONTROL_RATE_HZ` (100 Hz) and integrated with
the midpoint rule in one vectorised pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.scoring.types import FloatArray

CONTROL_RATE_HZ = 100
DT_S = 1.0 / CONTROL_RATE_HZ
LINEAR_ACCEL = 0.6  # m/s²
ANGULAR_ACCEL = 3.0  # rad/s²
ARC_SPEED = 0.5  # m/s


@dataclass(frozen=True, eq=False)
class Motion:
    """True planar motion of V in the floor frame F, sampled at `CONTROL_RATE_HZ`.

    `v` (N,) forward speed m/s and `omega` (N,) yaw rate rad/s are constant over sample interval i
    (from t_i to t_{i+1}); `x`, `y`, `theta` (N + 1,) are the poses at t_i = i / rate (s from start).
    `turning` (N,) marks samples of corners (arcs and turns in place), where wheels slip.
    """

    v: FloatArray
    omega: FloatArray
    x: FloatArray
    y: FloatArray
    theta: FloatArray
    turning: NDArray[np.bool_]

    @property
    def duration_s(self) -> float:
        return len(self.v) * DT_S

    @property
    def length_m(self) -> float:
        return float(np.abs(self.v).sum() * DT_S)


@dataclass(frozen=True)
class _Segments:
    cruise_v: FloatArray  # (S,) m/s
    cruise_w: FloatArray  # (S,) rad/s
    distance: FloatArray  # (S,) exact metres of the segment
    angle: FloatArray  # (S,) exact radians of the segment
    duration: FloatArray  # (S,) s
    ramp: FloatArray  # (S,) s
    turning: NDArray[np.bool_]


def _wrap(a: FloatArray) -> FloatArray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _segments(waypoints: FloatArray, rng: np.random.Generator) -> tuple[_Segments, float]:
    """Motion segments (without stops) for the route, and the initial heading (rad)."""
    legs = np.diff(waypoints, axis=0)
    lengths = np.linalg.norm(legs, axis=1)
    keep = lengths > 1e-6
    legs, lengths = legs[keep], lengths[keep]
    headings = np.arctan2(legs[:, 1], legs[:, 0])
    turns = _wrap(np.diff(headings))  # (K-1,) corner angles
    k = len(lengths)
    radius = rng.uniform(0.6, 1.2, k - 1)
    cut = radius * np.tan(np.abs(turns) / 2.0)
    room = 0.4 * np.minimum(lengths[:-1], lengths[1:])
    gentle = np.abs(turns) < np.radians(100.0)
    arc = gentle & (cut <= room) & (rng.random(k - 1) < 0.6) & (np.abs(turns) > 1e-3)
    cut = np.where(arc, cut, 0.0)
    straight = lengths.copy()
    straight[:-1] -= cut
    straight[1:] -= cut
    cruise = np.clip(rng.normal(1.0, 0.12, k), 0.6, 1.3)
    spin = np.sign(turns) * rng.uniform(0.8, 1.6, k - 1)
    # Interleave: straight_0, corner_0, straight_1, corner_1, ..., straight_{k-1}.
    s = 2 * k - 1
    cv, cw, dist, ang = np.zeros(s), np.zeros(s), np.zeros(s), np.zeros(s)
    turning = np.zeros(s, dtype=bool)
    cv[0::2], dist[0::2] = cruise, straight
    corner_v = np.where(arc, ARC_SPEED, 0.0)
    corner_w = np.where(arc, np.sign(turns) * ARC_SPEED / radius, spin)
    cv[1::2], cw[1::2] = corner_v, corner_w
    dist[1::2] = np.where(arc, radius * np.abs(turns), 0.0)
    ang[1::2] = turns
    turning[1::2] = True
    segs = _timed(cv, cw, dist, ang, turning)
    nonzero = segs.duration > 0.0
    segs = _Segments(*(getattr(segs, f)[nonzero] for f in _Segments.__dataclass_fields__))
    return segs, float(headings[0])


def _timed(
    cv: FloatArray, cw: FloatArray, dist: FloatArray, ang: FloatArray, turning: NDArray[np.bool_]
) -> _Segments:
    """Durations and ramps of trapezoidal profiles: cruise for amount / rate, ramps at the accel."""
    # The cruise rate of a segment is v for straights/arcs, |ω| for turns in place.
    rate = np.where(cv > 0.0, cv, np.abs(cw))
    amount = np.where(cv > 0.0, dist, np.abs(ang))
    accel = np.where(cv > 0.0, LINEAR_ACCEL, ANGULAR_ACCEL)
    with np.errstate(divide="ignore", invalid="ignore"):
        cruise_time = np.where(rate > 0.0, amount / rate, 0.0)
    ramp = np.minimum(rate / accel, cruise_time)
    # At least a few samples per segment, so that none is lost between two sample midpoints.
    duration = np.where(amount > 1e-9, np.maximum(cruise_time + ramp, 5.0 * DT_S), 0.0)
    return _Segments(cv, cw, dist, ang, duration, ramp, turning)


def _with_stops(segs: _Segments, stop_total_s: float, rng: np.random.Generator) -> _Segments:
    """Insert stationary periods (start, end and random places) that add up to `stop_total_s`."""
    n = len(segs.duration)
    length = float(segs.distance.sum())
    inner = int(rng.poisson(max(length, 1.0) / 120.0))
    count = inner + 2
    shares = rng.dirichlet(np.full(count, 1.2))
    durations = shares * max(stop_total_s, 0.0)
    durations[0] = max(durations[0], 1.5)  # at rest when recording starts (VIO initialisation)
    durations[-1] = max(durations[-1], 1.0)
    where = np.concatenate([[0], np.sort(rng.integers(1, max(n, 2), inner)), [n]])
    fields = list(_Segments.__dataclass_fields__)
    arrays = {f: getattr(segs, f) for f in fields}
    stop = {
        "cruise_v": 0.0,
        "cruise_w": 0.0,
        "distance": 0.0,
        "angle": 0.0,
        "ramp": 0.0,
        "turning": False,
    }
    out = {}
    for f in fields:
        insert = durations if f == "duration" else np.full(count, stop[f], dtype=arrays[f].dtype)
        out[f] = np.insert(arrays[f], where, insert)
    return _Segments(**out)


def simulate_motion(waypoints: FloatArray, duration_s: float | None, rng: np.random.Generator) -> Motion:
    """Drive the route; stop time fills up to `duration_s` (None: 25 % of the moving time)."""
    segs, heading0 = _segments(waypoints, rng)
    moving = float(segs.duration.sum())
    if duration_s is not None and duration_s < moving * 1.02:
        # Too little time for this route at the drawn speeds: drive faster (delivery robots
        # top out around 1.3 m/s), keep a few seconds of rest.
        factor = moving / max(duration_s - 5.0, 1.0)
        linear = segs.cruise_v > 0.0
        cruise = np.minimum(segs.cruise_v * factor, 1.3)
        gain = np.where(linear, cruise / np.where(linear, segs.cruise_v, 1.0), 1.0)
        segs = _timed(cruise, segs.cruise_w * gain, segs.distance, segs.angle, segs.turning)
        moving = float(segs.duration.sum())
    stop_total = (duration_s - moving) if duration_s is not None else 0.25 * moving
    segs = _with_stops(segs, max(stop_total, 2.5), rng)
    return _sample(segs, heading0, waypoints[0])


def _sample(segs: _Segments, heading0: float, start: FloatArray) -> Motion:
    ends = np.cumsum(segs.duration)
    n = int(np.ceil(ends[-1] / DT_S))
    t_mid = (np.arange(n) + 0.5) * DT_S
    seg = np.minimum(np.searchsorted(ends, t_mid, side="right"), len(ends) - 1)
    tau = t_mid - (ends[seg] - segs.duration[seg])
    T, ramp = segs.duration[seg], segs.ramp[seg]
    with np.errstate(divide="ignore", invalid="ignore"):
        shape = np.where(ramp > 0.0, np.clip(np.minimum(tau, T - tau) / ramp, 0.0, 1.0), 1.0)
    v = segs.cruise_v[seg] * shape
    w = segs.cruise_w[seg] * shape
    # Rescale each segment's samples to its exact length and angle (removes sampling error).
    count = len(segs.duration)
    v_sum = np.bincount(seg, weights=v, minlength=count) * DT_S
    w_sum = np.bincount(seg, weights=w, minlength=count) * DT_S
    with np.errstate(divide="ignore", invalid="ignore"):
        v_scale = np.where(v_sum > 0.0, segs.distance / v_sum, 0.0)
        w_scale = np.where(w_sum != 0.0, segs.angle / w_sum, 0.0)
    v = v * v_scale[seg]
    w = w * w_scale[seg]
    dtheta = w * DT_S
    theta = heading0 + np.concatenate([[0.0], np.cumsum(dtheta)])
    mid = theta[:-1] + 0.5 * dtheta
    x = start[0] + np.concatenate([[0.0], np.cumsum(v * DT_S * np.cos(mid))])
    y = start[1] + np.concatenate([[0.0], np.cumsum(v * DT_S * np.sin(mid))])
    return Motion(v=v, omega=w, x=x, y=y, theta=theta, turning=segs.turning[seg])


def interpolate_planar(motion: Motion, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(x, y, θ) of V at times `t_s` (s from the motion's start), linear between samples."""
    grid = np.arange(len(motion.x)) * DT_S
    return (
        np.interp(t_s, grid, motion.x),
        np.interp(t_s, grid, motion.y),
        np.interp(t_s, grid, motion.theta),
    )
