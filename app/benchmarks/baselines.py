"""Baseline methods of a generated benchmark, simulated from the true motion, and their archives.

Each baseline is written as a real submission (DESIGN §6): `OUT/baselines/<track>/<method>.zip`
holding `<session>.txt` (TUM, `/` → `__`) for every session of the track, plus `<method>.json`
with the method's metadata. Error models (all deterministic for the generator's seed):

- `wheel-odometry` (setting `wheel`): the session's own `odometry.txt`, expressed in the
  gravity-aligned vehicle frame at the start, `T_V(t0)C = T_VC · T_C(t0)C`, so that 4-DOF
  alignment applies. Drift comes from the encoder error model (radius, wheel base, slip, bumps).
- `vio-drifting` (setting `mono+IMU`, declared monocular): a VINS-Mono-like visual-inertial
  odometry without wheel input: on planar motion scale is weakly observable, so a per-session
  scale error (σ 1.2 %) random-walks with distance (σ 0.2 %/√m); heading random-walks with
  distance (σ 0.1°/√m) plus a gyro-bias like rate (σ 0.5°/min); about one tracking failure per
  500 m causes a jump (0.3–1.5 m, σ 2° in heading) that the estimate keeps; 1 cm / 0.1° jitter.
  Its first second is missing (initialisation).
- `slam-loop-closed` (setting `mono+IMU+wheel`): an encoder-aided VIO with loop closure and bundle
  adjustment (the paper's maplab "opt."): bounded, smooth errors — three sinusoids along the path
  with 3–12 cm amplitude and 60–200 m wavelength per axis, 0.2° in heading, 1 cm / 0.1° jitter.
- `place-recognizer` (setting `mono`): metric localizations of 1 Hz query frames against the
  location's mapping session, in its gravity-aligned map frame G (= the mapping session's W_L).
  A query can be localized only where the mapping session passed within 2 m; the chance is
  0.8 × view overlap (1 looking within 45° of a mapped direction, 0.15 otherwise) × local texture
  (a fixed random field on a 4 m grid of the floor) × a lighting factor: at locations that depend
  on daylight, recall falls (to 60 %) with the time-of-day difference to the mapping session and
  almost vanishes after dusk (paper Table III, B2_F1 at 17:30). Pose noise 6 cm / 0.6°; 1.5 % of
  localizations are gross errors that put the robot at the twin junction one corridor module away
  (repetitive scenes), 0.3 % fail the gravity check (25° tilt). A session may end up with no
  localization at all (Table III has such a row); its file then holds only a comment line.

Expected order when scored (checked by the tests on the demo; measured on the paper preset, seed 0:
pooled t_err 0.54 % < 1.30 % < 1.57 %, mean ATE 0.14 m < 0.70 m < 2.75 m): SLAM < VIO < wheel
odometry on pooled drift and on ATE.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from app.benchmarks.generate.odometry import small_rotations
from app.benchmarks.naming import session_to_filename
from app.scoring.geometry import rot_z, se3_from_rt
from app.scoring.types import FloatArray, IntArray

ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed member times: archives are byte-identical per seed


@dataclass(frozen=True)
class BaselineMethod:
    name: str
    setting: str
    description: str
    monocular: bool = False


WHEEL_ODOMETRY = BaselineMethod(
    "wheel-odometry", "wheel", "Dead reckoning of the two wheel encoders (the session's odometry.txt)."
)
VIO_DRIFTING = BaselineMethod(
    "vio-drifting",
    "mono+IMU",
    "Simulated monocular visual-inertial odometry without wheel input: scale and heading drift, "
    "occasional tracking jumps.",
    monocular=True,
)
SLAM_LOOP_CLOSED = BaselineMethod(
    "slam-loop-closed",
    "mono+IMU+wheel",
    "Simulated encoder-aided VIO with loop closure and bundle adjustment: small bounded errors.",
)
PLACE_RECOGNIZER = BaselineMethod(
    "place-recognizer",
    "mono",
    "Simulated metric place recognition at 1 Hz against the mapping session: recall depends on "
    "texture and lighting, a few gross errors in repetitive corridors.",
)
TRAJECTORY_BASELINES = (WHEEL_ODOMETRY, VIO_DRIFTING, SLAM_LOOP_CLOSED)


def _planar(x: FloatArray, y: FloatArray, yaw: FloatArray) -> FloatArray:
    return se3_from_rt(rot_z(yaw), np.stack([x, y, np.zeros_like(x)], axis=1))


def random_planar_frame(rng: np.random.Generator, extent_m: float = 30.0) -> FloatArray:
    """(4, 4) a gravity-aligned frame with random heading and offset (a method's own world)."""
    T = _planar(
        rng.uniform(-extent_m, extent_m, 1),
        rng.uniform(-extent_m, extent_m, 1),
        rng.uniform(-np.pi, np.pi, 1),
    )
    return np.asarray(T[0])


def _jitter(T: FloatArray, rng: np.random.Generator, pos_m: float, angle_deg: float) -> FloatArray:
    n = len(T)
    out = T.copy()
    out[:, :3, 3] += rng.normal(0.0, pos_m, (n, 3))
    a = np.radians(rng.normal(0.0, angle_deg, (3, n)))
    out[:, :3, :3] = small_rotations(a[0], a[1], a[2]) @ T[:, :3, :3]
    return out


def drifting_vio(t_s: FloatArray, T_FC: FloatArray, rng: np.random.Generator) -> tuple[IntArray, FloatArray]:
    """(kept pose indices, (M, 4, 4) estimated T_WvC) from true camera poses `T_FC` at times `t_s`."""
    n = len(T_FC)
    p = T_FC[:, :3, 3]
    dp = np.diff(p, axis=0)
    ds = np.linalg.norm(dp[:, :2], axis=1)
    dt = np.diff(t_s)
    scale = (1.0 + rng.normal(0.0, 0.012)) * np.exp(np.cumsum(rng.normal(0.0, 0.002, n - 1) * np.sqrt(ds)))
    bias = np.radians(rng.normal(0.0, 0.5)) / 60.0  # rad/s
    dpsi = bias * dt + np.radians(rng.normal(0.0, 0.1, n - 1)) * np.sqrt(ds)
    # Tracking failures: a few jumps that the estimate keeps.
    jumps = int(rng.poisson(max(float(ds.sum()), 1.0) / 500.0))
    at = rng.integers(0, n - 1, jumps)
    jump_pos = np.zeros((n - 1, 3))
    direction = rng.uniform(-np.pi, np.pi, jumps)
    size = rng.uniform(0.3, 1.5, jumps)
    np.add.at(
        jump_pos, at, np.stack([size * np.cos(direction), size * np.sin(direction), np.zeros(jumps)], axis=1)
    )
    np.add.at(dpsi, at, np.radians(rng.normal(0.0, 2.0, jumps)))
    psi = np.concatenate([[0.0], np.cumsum(dpsi)])
    Rz = rot_z(psi)
    step = scale[:, None] * np.einsum("nij,nj->ni", Rz[1:], dp) + jump_pos
    est = np.empty_like(T_FC)
    est[:, :3, :3] = Rz @ T_FC[:, :3, :3]
    est[:, :3, 3] = p[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(step, axis=0)])
    est[:, 3] = [0.0, 0.0, 0.0, 1.0]
    est = random_planar_frame(rng)[None] @ _jitter(est, rng, 0.01, 0.1)
    keep = np.flatnonzero(t_s >= t_s[0] + 1.0)
    return keep, est[keep]


def loop_closed_slam(T_FC: FloatArray, rng: np.random.Generator) -> FloatArray:
    """(N, 4, 4) estimated T_WsC with smooth bounded errors (loop-closed, bundle-adjusted)."""
    p = T_FC[:, :3, 3]
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1))])
    amp = rng.uniform(0.03, 0.12, (3, 2))
    wavelength = rng.uniform(60.0, 200.0, (3, 2))
    phase = rng.uniform(0.0, 2 * np.pi, (3, 2))
    err = np.sum(amp[None] * np.sin(2 * np.pi * d[:, None, None] / wavelength[None] + phase[None]), axis=1)
    yaw_err = np.radians(0.2) * np.sin(2 * np.pi * d / rng.uniform(80.0, 200.0) + rng.uniform(0, 2 * np.pi))
    est = T_FC.copy()
    est[:, :2, 3] += err
    est[:, :3, :3] = rot_z(yaw_err) @ T_FC[:, :3, :3]
    result: FloatArray = random_planar_frame(rng)[None] @ _jitter(est, rng, 0.01, 0.1)
    return result


def dusk_hour(when: datetime) -> float:
    """Local hour when indoor daylight fades at ~40° N: 30 min after sunset (≈16:53 … 19:46)."""
    day_of_year = when.timetuple().tm_yday
    return 18.15 + 1.55 * float(np.cos(2 * np.pi * (day_of_year - 172) / 365.0)) + 0.5


def lighting_factor(test_start: datetime, map_start: datetime, daylight: float) -> float:
    """Recall factor from lighting: 1 at artificially lit places, falls with daylight change."""
    hour = test_start.hour + test_start.minute / 60.0
    map_hour = map_start.hour + map_start.minute / 60.0
    light = 1.0 / (1.0 + np.exp(-(dusk_hour(test_start) - hour) / 0.1))
    same_light = 0.6 + 0.4 * np.exp(-(((hour - map_hour) / 4.0) ** 2))
    bright = (1.0 - daylight) + daylight * same_light
    return float(light * bright + (1.0 - light) * (1.0 - daylight) ** 2)


def texture(xy: FloatArray, seed: int, cell_m: float = 4.0) -> FloatArray:
    """(N,) localizability in [0.35, 1] of floor positions: a fixed random value per grid cell."""
    c = np.floor(xy / cell_m)
    h = np.sin(c[:, 0] * 12.9898 + c[:, 1] * 78.233 + (seed % 100_003) * 0.001) * 43758.5453
    return 0.35 + 0.65 * (h - np.floor(h))


def camera_heading(T: FloatArray) -> FloatArray:
    """(N,) heading in the floor plane of the camera's optical axis (z of C)."""
    return np.arctan2(T[:, 1, 2], T[:, 0, 2])


def place_recognizer(
    T_FC_test: FloatArray,
    T_FC_map: FloatArray,
    T_GF: FloatArray,
    recall_factor: float,
    spacing_m: tuple[float, float],
    texture_seed: int,
    rng: np.random.Generator,
    *,
    every: int = 10,
) -> tuple[IntArray, FloatArray]:
    """(indices of localized images, (M, 4, 4) T_GC) for 1 Hz queries of a test session."""
    query = np.arange(0, len(T_FC_test), every)
    Tq = T_FC_test[query]
    xy = Tq[:, :2, 3]
    tree = cKDTree(T_FC_map[:, :2, 3])
    dist, idx = tree.query(xy, k=16, distance_upper_bound=2.0)
    valid = np.isfinite(dist)
    map_heading = np.concatenate([camera_heading(T_FC_map), [0.0]])
    dh = np.abs((camera_heading(Tq)[:, None] - map_heading[idx] + np.pi) % (2 * np.pi) - np.pi)
    # Views within 45° of a mapped one match well; with the 166° fisheye, looking back along a
    # corridor the map was driven in the other direction still matches now and then.
    same_way = np.any(valid & (dh < np.radians(45.0)), axis=1)
    other_way = np.any(valid, axis=1) & ~same_way
    coverage = np.where(same_way, 1.0, np.where(other_way, 0.15, 0.0))
    p = 0.8 * texture(xy, texture_seed) * recall_factor * coverage
    hit = rng.random(len(query)) < p
    chosen = query[hit]
    est = T_GF[None] @ _jitter(T_FC_test[chosen], rng, 0.06, 0.6)
    m = len(chosen)
    gross = rng.random(m) < 0.015
    axis = rng.integers(0, 2, m)
    sign = rng.choice([-1.0, 1.0], m)
    shift_F = np.zeros((m, 3))
    shift_F[np.arange(m), axis] = sign * np.asarray(spacing_m)[axis]
    shift_G = shift_F @ T_GF[:3, :3].T
    est[gross, :3, 3] += shift_G[gross]
    tilted = rng.random(m) < 0.003
    tilt = small_rotations(np.full(m, np.radians(25.0)), np.zeros(m), np.zeros(m))
    est[tilted, :3, :3] = est[tilted, :3, :3] @ tilt[tilted]
    return chosen, est


class ArchiveWriter:
    """A deterministic submission zip: members in the order written, fixed dates and permissions."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._zip = zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6)
        self.count = 0

    def add(self, session: str, text: str) -> None:
        info = zipfile.ZipInfo(session_to_filename(session), date_time=ZIP_DATE)
        info.compress_type = zipfile.ZIP_DEFLATED
        info.external_attr = 0o644 << 16
        self._zip.writestr(info, text.encode("utf-8"), compresslevel=6)
        self.count += 1

    def close(self) -> None:
        self._zip.close()


def write_metadata(path: Path, method: BaselineMethod, track: str, sessions: int) -> None:
    data = {
        "method": method.name,
        "track": track,
        "format": "tum",
        "setting": method.setting,
        "monocular": method.monocular,
        "description": method.description,
        "baseline": True,
        "sessions": sessions,
    }
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n", encoding="utf-8")


@contextmanager
def baseline_archives(
    root: Path, entries: list[tuple[str, BaselineMethod]]
) -> Iterator[dict[tuple[str, str], ArchiveWriter]]:
    """Open `root/<track>/<method>.zip` for each (track, method); close them and write metadata."""
    writers = {(track, m.name): ArchiveWriter(root / track / f"{m.name}.zip") for track, m in entries}
    try:
        yield writers
    finally:
        for track, method in entries:
            writer = writers[(track, method.name)]
            writer.close()
            write_metadata(root / track / f"{method.name}.json", method, track, writer.count)
