"""Place recognition: the vectorised scorer vs the literal per-localization baseline, side by side.

A DRIVE-like session: a 10 Hz reference of 100 000 poses (2.8 h at ~1 m/s, turns and stops) and
10 000 localizations at 1 Hz in a rotated map frame, with 1 % gross outliers, 0.2 % gravity flips
and 5 % of the localizations exactly on reference stamps (the others between two). Both
implementations run on the same input; the script checks that they give the same numbers (weights
and N_fp exactly, Mahalanobis distances d to 1e-11 relative + 1e-11 absolute (the gate is
9.348), s_PRF and L to 1e-12) and prints the
times and their ratio.

    .venv/bin/python bench/bench_placerec.py [--n-ref 100000] [--n-loc 10000] [--repeat 5]

The literal baseline is bench/baselines/placerec_literal.py. The comparison is like for like:
absolute recall (not part of the paper's algorithm) is off for the timed vectorised run and timed
separately below it.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import platform
import statistics
import time
from pathlib import Path
from types import ModuleType

import numpy as np
from scipy.spatial.transform import Rotation

from app.scoring import SCORER_VERSION
from app.scoring.geometry import R_C_CP, rot_z
from app.scoring.interpolation import interpolate_se3
from app.scoring.placerec import PlaceRecOptions, PlaceRecResult, evaluate_place_recognition
from app.scoring.trajectory import Trajectory

S = 1_000_000_000


def load_literal() -> ModuleType:
    path = Path(__file__).resolve().parent / "baselines" / "placerec_literal.py"
    spec = importlib.util.spec_from_file_location("placerec_literal", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def make_session(n_ref: int, n_loc: int, seed: int = 0) -> tuple[Trajectory, Trajectory]:
    rng = np.random.default_rng(seed)
    rate_hz = 10.0
    t_ref = 1_537_000_000 * S + np.arange(n_ref, dtype=np.int64) * round(S / rate_hz)
    turn = rng.normal(0.0, 0.02, n_ref)
    turn[rng.choice(n_ref, n_ref // 500, replace=False)] += rng.choice([-1.0, 1.0], n_ref // 500) * 1.3
    heading = np.cumsum(turn)
    speed = np.clip(1.0 + rng.normal(0.0, 0.1, n_ref), 0.0, None)
    for start in rng.choice(n_ref - 100, n_ref // 2000, replace=False):
        speed[start : start + 50] = 0.0  # 5 s stops
    xy = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * (speed / rate_hz)[:, None], axis=0)
    xyz = np.column_stack([xy, 0.4 + 0.005 * rng.normal(size=n_ref)])
    tilt = np.radians(0.5) * rng.normal(size=(n_ref, 2))
    R_WC = Rotation.from_euler("ZYX", np.column_stack([heading, tilt])).as_matrix() @ R_C_CP.T
    ref = Trajectory.create(t_ref, xyz, Rotation.from_matrix(R_WC).as_quat())

    # Localizations at 1 Hz image frames, which sit ~20 ms after the reference's (lidar) stamps;
    # 5 % of them exactly on a stamp.
    k = np.arange(n_loc, dtype=np.int64)
    t_loc = t_ref[0] + k * S + 20_000_000 + rng.integers(-3_000_000, 3_000_000, n_loc)
    t_loc = t_loc[t_loc <= t_ref[-1]]
    on_stamp = rng.choice(t_loc.size, t_loc.size // 20, replace=False)
    t_loc[on_stamp] = t_ref[np.searchsorted(t_ref, t_loc[on_stamp]) - 1]
    t_loc = np.unique(t_loc)
    at = interpolate_se3(ref.t_ns, ref.positions, ref.quat_xyzw, t_loc)
    n = t_loc.size
    R_GW = rot_z(np.array([2.2]))[0]
    p_G = at.positions @ R_GW.T + [35.0, -80.0, 1.0] + rng.normal(0.0, 0.05, (n, 3))
    noise = Rotation.from_rotvec(rng.normal(0.0, math.radians(1.0), (n, 3))).as_matrix()
    R_G = R_GW @ at.rotations @ noise
    bad = rng.choice(n, n // 100 + n // 500, replace=False)
    gross, flipped = bad[: n // 100], bad[n // 100 :]
    p_G[gross] += rng.uniform(3.0, 20.0, (gross.size, 3)) * rng.choice([-1.0, 1.0], (gross.size, 3))
    R_G[gross] = rot_z(rng.uniform(-math.pi, math.pi, gross.size)) @ R_G[gross]
    roll = R_C_CP @ Rotation.from_euler("x", 90, degrees=True).as_matrix() @ R_C_CP.T
    R_G[flipped] = R_G[flipped] @ roll
    return ref, Trajectory.create(t_loc, p_G, Rotation.from_matrix(R_G).as_quat())


def check_same(vec: PlaceRecResult, lit: dict[str, object]) -> list[str]:
    problems = []
    if vec.weights.tolist() != lit["weights"]:
        problems.append("weights differ")
    if (vec.n_fp, vec.n_tp) != (lit["n_fp"], lit["n_tp"]):
        problems.append(f"N_fp/N_tp differ: {(vec.n_fp, vec.n_tp)} vs {(lit['n_fp'], lit['n_tp'])}")
    d_lit = np.asarray(lit["distances"], dtype=np.float64)
    if d_lit.shape != vec.chain.distance.shape or not np.allclose(
        vec.chain.distance, d_lit, rtol=1e-11, atol=1e-11
    ):
        problems.append("Mahalanobis distances differ")
    if not math.isclose(vec.length_m, float(lit["length_m"]), rel_tol=1e-12):  # type: ignore[arg-type]
        problems.append("L differs")
    s_lit = lit["s_prf"]
    if vec.s_prf is None or s_lit is None or not math.isclose(vec.s_prf, float(s_lit), rel_tol=1e-12):  # type: ignore[arg-type]
        problems.append("s_PRF differs")
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n-ref", type=int, default=100_000)
    parser.add_argument("--n-loc", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    literal = load_literal()
    ref, loc = make_session(args.n_ref, args.n_loc)
    print(f"drivebench scorer {SCORER_VERSION}; python {platform.python_version()}, numpy {np.__version__}")
    print(f"session: {len(ref)} reference poses (10 Hz), {len(loc)} localizations")

    vec_times = []
    vec: PlaceRecResult | None = None
    for _ in range(args.repeat):
        start = time.perf_counter()
        vec = evaluate_place_recognition(ref, loc, PlaceRecOptions(), reference_is_ground_truth=False)
        vec_times.append(time.perf_counter() - start)
    assert vec is not None
    start = time.perf_counter()
    with_recall = evaluate_place_recognition(ref, loc, PlaceRecOptions())
    recall_time = time.perf_counter() - start

    start = time.perf_counter()
    lit = literal.evaluate(ref.t_ns, ref.positions, ref.quat_xyzw, loc.t_ns, loc.positions, loc.quat_xyzw)
    lit_time = time.perf_counter() - start

    problems = check_same(vec, lit)
    d = np.asarray(lit["distances"])
    worst = float(np.max(np.abs(vec.chain.distance - d) / d))
    worst_abs = float(np.max(np.abs(vec.chain.distance - d)))
    best = min(vec_times)
    median = statistics.median(vec_times)
    print(
        f"result: N_p {vec.n_p}, N_fp {vec.n_fp:g}, N_tp {vec.n_tp:g}, L {vec.length_m:.2f} m, "
        f"t_n {vec.duration_s:.1f} s, N_tp/L {vec.n_tp_per_m:.4f}, s_PRF {vec.s_prf:.4f}, "
        f"{vec.chain.pairs.shape[0]} chain pairs"
    )
    print(
        f"same numbers: {'yes' if not problems else 'NO: ' + '; '.join(problems)} "
        f"(weights, N_fp identical; d differs by at most {worst_abs:.1e} absolute, {worst:.1e} relative)"
    )
    print(
        f"vectorised (paper metrics, best of {args.repeat}): {best * 1e3:8.1f} ms"
        f"  (median {median * 1e3:.1f} ms)"
    )
    print(f"literal baseline (one run):                {lit_time * 1e3:8.1f} ms")
    print(f"speed-up: {lit_time / best:.0f}x (best), {lit_time / median:.0f}x (median)")
    assert with_recall.recall is not None
    print(
        f"vectorised incl. absolute recall (one run): {recall_time * 1e3:.1f} ms; recall % "
        f"{', '.join(f'{p:.1f}' for p in with_recall.recall.percent)} of {with_recall.recall.queries} queries"
    )
    return 0 if not problems else 1


if __name__ == "__main__":
    raise SystemExit(main())
