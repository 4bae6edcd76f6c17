"""`drivebench placerec REF LOC`: the metric place-recognition evaluation on local files (DESIGN.md §4.8, §9).

REF is the test session's reference camera trajectory: its ground truth `T_WC` by default, or with
`--reference-kind odometry` the session's `odometry.txt` as it is stored, `T_C(t0)C` (world = the first
camera frame, z forward), which is re-expressed in the pseudo-camera frame at t0 (z up) before
scoring (`odometry_reference`); LOC holds the localizations `T_GC` against the
mapping session's map. Prints a table, or with `--json` exactly the §9 object. Bad input: one
`error:` line, exit 2. numpy / scipy are imported inside the handler so other commands start fast.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.commands.arguments import finite_float
from app.core.errors import UserError

if TYPE_CHECKING:
    from app.scoring.placerec import PlaceRecResult
    from app.scoring.trajectory import Trajectory
    from app.scoring.types import IntArray

FORMATS = ("tum", "kitti", "euroc", "drive")


MIN_INTERVAL_M = 0.01
"""Smallest s_PRF bin length accepted on the command line (m): 1 cm is far below any localizer's
spacing; smaller values only make the histogram huge."""


def _interval_m(text: str) -> float:
    value = finite_float(text)
    if value < MIN_INTERVAL_M:
        raise argparse.ArgumentTypeError(
            f"the s_PRF bin length must be at least {MIN_INTERVAL_M:g} m, got {text!r}"
        )
    return value


def _gravity_deg(text: str) -> float:
    value = finite_float(text)
    if not 0.0 < value < 180.0:
        raise argparse.ArgumentTypeError(
            f"the gravity threshold must be strictly between 0 and 180 degrees, got {text!r}"
        )
    return value


def register(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "placerec",
        help="evaluate metric place recognition (N_fp, N_tp/L, s_PRF, absolute recall)",
        description=(
            "Metric place recognition as in the DRIVE paper (sec. V-A): outliers by the gravity check "
            "and the chain test against the reference's relative motion, N_tp/L, N_tp/t_n, s_PRF; "
            "plus absolute recall at (0.25 m, 2 deg), (0.5 m, 5 deg), (5 m, 10 deg) when the "
            "reference is the ground truth."
        ),
    )
    parser.add_argument(
        "ref", type=Path, metavar="REF", help="reference camera poses T_WC of the test session"
    )
    parser.add_argument("loc", type=Path, metavar="LOC", help="localizations T_GC in the map frame")
    parser.add_argument("--ref-format", choices=FORMATS, default="tum", help="reference format (default tum)")
    parser.add_argument(
        "--loc-format", choices=FORMATS, default="tum", help="localization format (default tum)"
    )
    parser.add_argument("--ref-times", type=Path, metavar="FILE", help="timestamps of a KITTI reference")
    parser.add_argument("--loc-times", type=Path, metavar="FILE", help="timestamps of KITTI localizations")
    parser.add_argument(
        "--mode",
        choices=("paper", "strict"),
        default="paper",
        help="paper: sqrt-Mahalanobis > 9.348 fails a pair, as the authors; strict: squared (default paper)",
    )
    parser.add_argument(
        "--interval-m",
        type=_interval_m,
        default=5.0,
        metavar="M",
        help=f"s_PRF bin length Δ in m, at least {MIN_INTERVAL_M:g} (5)",
    )
    parser.add_argument(
        "--gravity-deg",
        type=_gravity_deg,
        default=15.0,
        metavar="DEG",
        help="gravity check threshold in degrees, in (0, 180) (15)",
    )
    parser.add_argument(
        "--reference-kind",
        choices=("groundtruth", "odometry"),
        default="groundtruth",
        help="what REF is: groundtruth (T_WC, z up) or odometry (the session's odometry.txt, "
        "T_C(t0)C, re-expressed in the pseudo-camera frame at t0, z up); absolute recall needs the "
        "ground truth (default groundtruth)",
    )
    parser.add_argument(
        "--query-times",
        type=Path,
        metavar="FILE",
        help="the session's image timestamps (e.g. image_timestamps.txt), subsampled to 1 Hz for "
        "absolute recall (default: REF's own stamps subsampled to 1 Hz; for the ground truth these "
        "are the image times)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object (DESIGN.md §9)")
    parser.set_defaults(handler=run_placerec)


def _load(path: Path, fmt: str, times: Path | None, flag: str, *, allow_empty: bool = False) -> Trajectory:
    from app.scoring.formats import read_timestamps, read_trajectory

    if fmt == "kitti" and times is None:
        raise UserError(f"{path}: KITTI files have no timestamps; pass {flag} FILE")
    times_ns = read_timestamps(times) if fmt == "kitti" and times is not None else None
    return read_trajectory(path, fmt, times_ns=times_ns, allow_empty=allow_empty)


def _load_localizations(path: Path, fmt: str, times: Path | None) -> Trajectory:
    """Like `_load`, but a file without any pose (only blank lines and `#` comments) is a valid
    answer for place recognition: the method localized no frame (N_p = 0)."""
    return _load(path, fmt, times, "--loc-times", allow_empty=True)


def _query_times(path: Path | None) -> IntArray | None:
    if path is None:
        return None
    from app.scoring.formats import read_timestamps
    from app.scoring.placerec_recall import select_query_frames

    return select_query_frames(read_timestamps(path))


def run_placerec(args: argparse.Namespace) -> int:
    from app.scoring.json_safe import json_safe
    from app.scoring.placerec import (
        PlaceRecMode,
        PlaceRecOptions,
        evaluate_place_recognition,
        odometry_reference,
    )

    reference = _load(args.ref, args.ref_format, args.ref_times, "--ref-times")
    if args.reference_kind == "odometry":
        # odometry.txt is T_C(t0)C (z forward); §4.8 needs a z-up world: T_Cp0_C.
        reference = odometry_reference(reference)
    localizations = _load_localizations(args.loc, args.loc_format, args.loc_times)
    options = PlaceRecOptions(
        mode=PlaceRecMode(args.mode), interval_m=args.interval_m, gravity_deg=args.gravity_deg
    )
    is_gt = args.reference_kind == "groundtruth"
    if args.query_times is not None and not is_gt:
        raise UserError(
            "--query-times is only used for absolute recall, which needs --reference-kind groundtruth"
        )
    result = evaluate_place_recognition(
        reference,
        localizations,
        options,
        query_t_ns=_query_times(args.query_times),
        reference_is_ground_truth=is_gt,
    )
    if args.json:
        sys.stdout.write(json.dumps(json_safe(result.to_dict()), allow_nan=False) + "\n")
    else:
        sys.stdout.write(format_result(result, ref_name=str(args.ref), loc_name=str(args.loc)))
    return 0


def _number(value: float | None, digits: int, unit: str = "") -> str:
    if value is None:
        return "n/a"
    return f"{value:.{digits}f}{unit}"


def format_result(result: PlaceRecResult, *, ref_name: str, loc_name: str) -> str:
    """The human-readable table of `drivebench placerec`."""
    rows: list[tuple[str, str]] = [
        ("localizations N_p", str(result.n_p)),
        (
            "outliers N_fp",
            f"{result.n_fp:g}  (gravity failures {result.n_gravity_failures}, "
            f"failed pairs {result.n_failed_pairs} of {result.chain.pairs.shape[0]})",
        ),
        ("true positives N_tp", f"{result.n_tp:g}"),
        ("path length L", _number(result.length_m, 2, " m")),
        ("duration t_n", _number(result.duration_s, 2, " s")),
        ("N_tp / L", _number(result.n_tp_per_m, 3, " per m")),
        ("N_tp / t_n", _number(result.n_tp_per_s, 3, " per s")),
        (
            f"s_PRF (Δ = {result.options.interval_m:g} m)",
            _number(result.s_prf, 3) if result.s_prf is not None else f"n/a ({result.s_prf_reason})",
        ),
    ]
    if result.recall is not None:
        for (metres, degrees), pct, count in zip(
            result.recall.thresholds, result.recall.percent, result.recall.localized, strict=True
        ):
            rows.append(
                (f"recall ({metres:g} m, {degrees:g}°)", f"{pct:.1f} %  ({count} of {result.recall.queries})")
            )
        rows.append(("query frames answered", f"{result.recall.answered} of {result.recall.queries}"))
        if result.recall.reason is not None:
            rows.append(("map frame T_WG", f"not estimated: {result.recall.reason}"))
    width = max(len(name) for name, _ in rows)
    lines = [
        f"place recognition ({result.mode} mode)",
        f"  reference      {ref_name}",
        f"  localizations  {loc_name}",
        "",
        *(f"  {name:<{width}}  {value}" for name, value in rows),
    ]
    return "\n".join(lines) + "\n"
