"""What the stored figures cost beside the scoring they follow (DESIGN.md §7).

For each session length (poses at 10 Hz on a ~1 m/s ground-robot path, a drifting estimate), it
times, in this process and after a warm-up (matplotlib imported, fonts cached, as in a worker that
has drawn once):

- scoring: `evaluate_trajectory` with the odometry track's defaults (the compute step's work),
- drawing: `draw_session` of a public session (trajectory, error, drift: three PNGs) and of a
  hidden one (error, drift), from the inputs the scoring code builds (`trajectory_plots`),
- place recognition: `evaluate_place_recognition` of one localization per second and the Fig. 4
  pair (localizations map, histogram),

and prints the best of `--repeat` runs, the ratio drawing / scoring, and the PNG sizes. The first
figure a fresh process draws also pays matplotlib's import (printed separately).

    .venv/bin/python bench/bench_figures.py                    # 2k, 20k, 200k poses
    .venv/bin/python bench/bench_figures.py --sizes 20000 --repeat 5
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from app.plots.figures import draw_session
from app.plots.inputs import placerec_plots, trajectory_plots
from app.scoring.evaluation import evaluate_trajectory
from app.scoring.placerec import evaluate_place_recognition
from app.scoring.trajectory import Trajectory

RATE_HZ = 10.0


def ground_truth(n: int, seed: int) -> Trajectory:
    """A planar-ish path at ~1 m/s with gentle turns, exact int ns times."""
    rng = np.random.default_rng(seed)
    t_ns = 1_538_000_000_000_000_000 + np.cumsum(rng.integers(90_000_000, 110_000_000, n))
    yaw = np.cumsum(rng.normal(0.0, 0.05, n))
    step = 1.0 / RATE_HZ
    xyz = np.stack([np.cumsum(np.cos(yaw) * step), np.cumsum(np.sin(yaw) * step), np.zeros(n)], axis=1)
    q = Rotation.from_euler("z", yaw[:, None]).as_quat()
    return Trajectory.create(t_ns, xyz, q)


def estimate(gt: Trajectory, seed: int) -> Trajectory:
    rng = np.random.default_rng(seed)
    drift = np.cumsum(rng.normal(0.0, 0.002, (len(gt), 3)), axis=0)
    return Trajectory.create(gt.t_ns, gt.positions + drift, gt.quat_xyzw)


def best_of(repeat: int, work: Callable[[], Any]) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = work()
        times.append(time.perf_counter() - start)
    return min(times), out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[2_000, 20_000, 200_000])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    print(f"python {platform.python_version()}, load average {os.getloadavg()[0]:.1f}")
    gt0 = ground_truth(500, 0)
    start = time.perf_counter()
    draw_session(
        trajectory_plots(evaluate_trajectory(gt0, estimate(gt0, 1)), title="warm-up", shows_groundtruth=True)
    )
    print(
        f"first figures of a fresh process (matplotlib import + fonts): {time.perf_counter() - start:.2f} s"
    )

    header = (
        f"{'poses':>8} {'score s':>8} {'public s':>9} {'hidden s':>9} {'pub/score':>10} {'largest PNG':>12}"
    )
    print(header)
    for n in args.sizes:
        gt = ground_truth(n, n)
        est = estimate(gt, n + 1)
        score_s, evaluation = best_of(args.repeat, partial(evaluate_trajectory, gt, est))
        public = trajectory_plots(evaluation, title=f"session of {n} poses", shows_groundtruth=True)
        hidden = trajectory_plots(evaluation, title=f"session of {n} poses", shows_groundtruth=False)
        public_s, drawn = best_of(args.repeat, partial(draw_session, public))
        hidden_s, _ = best_of(args.repeat, partial(draw_session, hidden))
        largest = max(len(f.png) for f in drawn)
        print(
            f"{n:>8} {score_s:>8.3f} {public_s:>9.3f} {hidden_s:>9.3f} "
            f"{public_s / score_s:>9.1f}x {largest:>11,d}B"
        )

    print(f"\n{'locs':>8} {'score s':>8} {'public s':>9} {'hidden s':>9} {'largest PNG':>12}")
    for n in args.sizes:
        gt = ground_truth(n, n)
        every = max(int(RATE_HZ), 1)
        locs = Trajectory.create(gt.t_ns[::every], gt.positions[::every], gt.quat_xyzw[::every])
        score_s, result = best_of(args.repeat, partial(evaluate_place_recognition, gt, locs))
        public_pr = placerec_plots(result, title="placerec", shows_groundtruth=True)
        hidden_pr = placerec_plots(result, title="placerec", shows_groundtruth=False)
        public_s, drawn = best_of(args.repeat, partial(draw_session, public_pr))
        hidden_s, _ = best_of(args.repeat, partial(draw_session, hidden_pr))
        largest = max(len(f.png) for f in drawn)
        print(f"{len(locs):>8} {score_s:>8.3f} {public_s:>9.3f} {hidden_s:>9.3f} {largest:>11,d}B")
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
