"""`drivebench evaluate REF EST` and `drivebench evaluate-dir REF_DIR EST_DIR` (DESIGN.md §9).

The same scorer as the leaderboard (`app.scoring`), on local files. Numbers are printed as a table, or
as the §9 JSON object with `--json`. numpy / scipy / matplotlib are imported inside the handlers so
that other `drivebench` commands start fast.

Exit codes: 0 all scored; 2 bad input (one `error:` line); `evaluate-dir` returns 1 when some
sequences could not be scored (they are reported in the output, the rest are still scored).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO, TypeVar

from app.commands.arguments import finite_float
from app.core.errors import UserError

# stdlib-only module (no numpy): the option bounds are shared with EvaluationOptions
from app.scoring.options import MAX_DRIFT_LENGTH_M, MAX_MAX_DIFF_S, MAX_OFFSET_S, MAX_RPE_DELTA

if TYPE_CHECKING:
    from app.scoring.evaluation import TrajectoryEvaluation
    from app.scoring.options import EvaluationOptions
    from app.scoring.trajectory import Trajectory
    from app.scoring.types import IntArray

FORMATS = ("tum", "kitti", "euroc", "drive")
TRAJECTORY_SUFFIXES = {".txt", ".csv", ".tum"}

T = TypeVar("T")

#: What `--compat TOOL` sets: each tool's own defaults (evo: evo_ape / evo_rpe's argparse defaults;
#: tum: the TUM RGB-D scripts evaluate_ate.py, and evaluate_rpe.py with --fixed_delta). `bench` is
#: the benchmark's protocol, used when no --compat is given. An explicit flag overrides any of them.
COMPAT_PRESETS: dict[str, dict[str, Any]] = {
    "bench": {
        "align": "posyaw",
        "association": "one-to-one",
        "max_diff": 0.02,
        "offset": 0.0,
        "rpe_delta": 2.0,
        "rpe_unit": "s",
        "rpe_pairs": "all",
        "rpe_pairs_from": "ref",
    },
    "evo": {
        "align": "none",
        "association": "nearest",
        "max_diff": 0.01,
        "offset": 0.0,
        "rpe_delta": 1.0,
        "rpe_unit": "f",
        "rpe_pairs": "consecutive",
        "rpe_pairs_from": "est",
    },
    "tum": {
        "align": "se3",
        "association": "one-to-one",
        "max_diff": 0.02,
        "offset": 0.0,
        "rpe_delta": 1.0,
        "rpe_unit": "s",
        "rpe_pairs": "all",
        "rpe_pairs_from": "est",
    },
}

#: KITTI files paired by index have no times: RPE separations default to evo's 1 frame.
INDEX_PAIRING_RPE = {"rpe_delta": 1.0, "rpe_unit": "f"}

EPILOG = """\
--compat evo   evo_ape / evo_rpe defaults: --align none --association nearest --max-diff 0.01
               --rpe-delta 1 --rpe-unit f --rpe-pairs consecutive --rpe-pairs-from est
               (`evo_ape -a` is `--compat evo --align se3`)
--compat tum   TUM RGB-D evaluate_ate.py (and evaluate_rpe.py --fixed_delta): --align se3
               --association one-to-one --max-diff 0.02 --rpe-delta 1 --rpe-unit s --rpe-pairs all
               --rpe-pairs-from est
Explicit flags override the preset. KITTI files without --times are paired row by row.
Metric definitions: docs/metrics.md."""


# ---------------------------------------------------------------------------------------------
# Parser


def _drift_lengths(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated metres like 10,20,50, got {text!r}"
        ) from None
    if not values or any(not (0 < v <= MAX_DRIFT_LENGTH_M) for v in values):  # False for NaN
        raise argparse.ArgumentTypeError(
            f"lengths must be positive numbers up to {MAX_DRIFT_LENGTH_M:g} m, got {text!r}"
        )
    return values


def _offset(text: str) -> float:
    value = finite_float(text)
    if abs(value) > MAX_OFFSET_S:
        raise argparse.ArgumentTypeError(f"must be within ±{MAX_OFFSET_S:g} s, got {text!r}")
    return value


def _max_diff(text: str) -> float:
    value = finite_float(text)
    if not (0.0 <= value <= MAX_MAX_DIFF_S):
        raise argparse.ArgumentTypeError(f"must be in [0, {MAX_MAX_DIFF_S:g}] s, got {text!r}")
    return value


def _rpe_delta(text: str) -> float:
    """(0, 1e7] here; whole frames and >= 1 ns are checked with the unit (EvaluationOptions)."""
    value = finite_float(text)
    if not (0.0 < value <= MAX_RPE_DELTA):
        raise argparse.ArgumentTypeError(f"must be in (0, {MAX_RPE_DELTA:g}], got {text!r}")
    return value


def _add_scoring_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("scoring options (defaults: the benchmark's odometry protocol)")
    group.add_argument("--ref-format", choices=FORMATS, default="tum", help="reference format (default tum)")
    group.add_argument("--est-format", choices=FORMATS, default="tum", help="estimate format (default tum)")
    group.add_argument(
        "--compat",
        choices=("evo", "tum"),
        help="set every option below to that tool's defaults (see the table at the end)",
    )
    # None: not given, so --compat (or the benchmark's protocol) decides
    group.add_argument(
        "--align",
        choices=("none", "se3", "sim3", "posyaw", "origin"),
        help="alignment of the estimate onto the reference (default posyaw: 4-DOF x, y, z, yaw)",
    )
    group.add_argument(
        "--association",
        choices=("one-to-one", "nearest"),
        help="time association: one-to-one greedy by |dt| (default) or evo's nearest",
    )
    group.add_argument("--max-diff", type=_max_diff, metavar="S", help="max |dt| in s (0.02)")
    group.add_argument("--offset", type=_offset, metavar="S", help="added to estimate times (s; 0)")
    group.add_argument("--rpe-delta", type=_rpe_delta, metavar="X", help="RPE separation (2)")
    group.add_argument("--rpe-unit", choices=("s", "m", "f"), help="unit of --rpe-delta (s)")
    group.add_argument("--rpe-pairs", choices=("all", "consecutive"), help="RPE pairing (default all)")
    group.add_argument(
        "--rpe-pairs-from",
        choices=("ref", "est"),
        help="measure RPE separations on the reference (default) or the estimate (evo's default)",
    )
    group.add_argument(
        "--drift-lengths",
        type=_drift_lengths,
        default=(10.0, 20.0, 50.0, 100.0, 200.0),
        metavar="L1,L2,..",
        help="drift segment lengths in metres (10,20,50,100,200)",
    )
    times_help = " (evaluate-dir: a directory of NAME.txt or NAME/times.txt)"
    group.add_argument("--times", type=Path, metavar="FILE", help="KITTI timestamps for both" + times_help)
    group.add_argument("--ref-times", type=Path, metavar="FILE", help="KITTI timestamps of the reference")
    group.add_argument("--est-times", type=Path, metavar="FILE", help="KITTI timestamps of the estimate")
    group.add_argument(
        "--duplicate-stamps",
        choices=("error", "keep-first", "keep-last"),
        default="error",
        help="repeated timestamps: refuse (default, as the server does) or keep the first/last pose",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object (DESIGN.md §9)")


def register(subparsers: Any) -> None:
    one: argparse.ArgumentParser = subparsers.add_parser(
        "evaluate",
        help="score a trajectory locally against a reference",
        description="Score an estimated trajectory against a reference: ATE, RPE and KITTI drift.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    one.add_argument("ref", type=Path, metavar="REF", help="reference (ground-truth) trajectory file")
    one.add_argument("est", type=Path, metavar="EST", help="estimated trajectory file")
    _add_scoring_options(one)
    one.add_argument(
        "--plot", type=Path, metavar="FILE", help="write a figure (top-down view, error over distance)"
    )
    one.set_defaults(handler=run_evaluate)

    many: argparse.ArgumentParser = subparsers.add_parser(
        "evaluate-dir",
        help="score every trajectory of a directory against the same-named references",
        description=(
            "Score each file of EST_DIR against the file of REF_DIR with the same name (extension\n"
            "ignored); missing or unscorable sequences are reported, the rest pooled.\n"
            "Exit code 0 when every sequence was scored, 1 when some failed, 2 when none could be."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    many.add_argument("ref_dir", type=Path, metavar="REF_DIR")
    many.add_argument("est_dir", type=Path, metavar="EST_DIR")
    _add_scoring_options(many)
    many.add_argument("--plot", type=Path, metavar="DIR", help="write one figure per sequence into DIR")
    many.set_defaults(handler=run_evaluate_dir)


# ---------------------------------------------------------------------------------------------
# Shared pieces


def option_values(args: argparse.Namespace, *, paired_by_index: bool = False) -> dict[str, Any]:
    """The scoring option values: explicit flags, else `--compat`'s preset, else the benchmark's.

    Poses paired by index carry no times: RPE then defaults to 1 frame, and a separation in
    seconds or a time offset is refused."""
    preset = dict(COMPAT_PRESETS[args.compat or "bench"])
    if paired_by_index:
        preset.update(INDEX_PAIRING_RPE)
    values = {
        key: getattr(args, key) if getattr(args, key) is not None else default
        for key, default in preset.items()
    }
    if paired_by_index and values["rpe_unit"] == "s":
        raise UserError(
            "KITTI poses paired by index have no times: use --rpe-unit f or m, or give --times FILE"
        )
    if paired_by_index and values["offset"] != 0.0:
        raise UserError("KITTI poses paired by index have no times: --offset needs --times FILE")
    return values


def options_from_args(args: argparse.Namespace, *, paired_by_index: bool = False) -> EvaluationOptions:
    from app.scoring.options import EvaluationOptions

    values = option_values(args, paired_by_index=paired_by_index)
    return EvaluationOptions(
        align=values["align"],
        association=values["association"],
        max_diff_s=values["max_diff"],
        offset_s=values["offset"],
        rpe_delta=values["rpe_delta"],
        rpe_unit=values["rpe_unit"],
        rpe_pairs=values["rpe_pairs"],
        rpe_pairs_from=values["rpe_pairs_from"],
        drift_lengths_m=tuple(args.drift_lengths),
    )


def _times_for(path: Path | None, name: str | None) -> IntArray | None:
    """Timestamps from FILE, or for `evaluate-dir` from DIR/<name>.txt or DIR/<name>/times.txt."""
    from app.scoring.formats import read_timestamps

    if path is None:
        return None
    if path.is_dir() and name is not None:
        for candidate in (path / f"{name}.txt", path / name / "times.txt"):
            if candidate.is_file():
                return read_timestamps(candidate)
        raise UserError(f"{path}: no timestamps file {name}.txt or {name}/times.txt")
    return read_timestamps(path)


#: One second per row: poses paired by index get the times 0, 1, 2, ... s, so that row i of the
#: reference and row i of the estimate associate (exactly) and nothing else does.
INDEX_STEP_NS = 1_000_000_000


def _load(
    path: Path,
    fmt: str,
    times_ns: IntArray | None,
    *,
    duplicates: str = "error",
    times_source: str | None = None,
) -> Trajectory:
    """Read one trajectory. KITTI needs `times_ns`: from a times file (`times_source` names it; its
    length must equal the number of poses) or, for poses paired by index, `index_times`."""
    from app.scoring.errors import InvalidTrajectoryFile
    from app.scoring.formats import read_trajectory

    if not path.is_file():
        raise UserError(f"{path}: no such file")
    if fmt == "kitti" and times_ns is None:
        raise UserError(
            f"{path}: KITTI files have no timestamps; pass --times FILE (or --ref-times/--est-times), "
            "or give no times at all to pair two KITTI files row by row"
        )
    try:
        traj = read_trajectory(
            path, fmt, times_ns=times_ns if fmt == "kitti" else None, duplicates=duplicates
        )
    except InvalidTrajectoryFile as exc:
        if "duplicate timestamp" in exc.problem and duplicates == "error":
            raise UserError(
                f"{exc}; to keep one pose per stamp pass --duplicate-stamps keep-first or keep-last"
            ) from None
        raise
    if fmt == "kitti" and times_source is not None and times_ns is not None and len(traj) != len(times_ns):
        raise UserError(
            f"{times_source}: {len(times_ns)} timestamps but {path} has {len(traj)} poses: "
            "row i of the poses is time i, so both must have the same length"
        )
    return traj


def index_times(path: Path) -> IntArray:
    """Times 0, 1, 2, ... s for the rows of a KITTI file paired by index (one per line at most)."""
    import numpy as np

    try:
        lines = path.read_bytes().count(b"\n") + 1
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return np.arange(lines, dtype=np.int64) * INDEX_STEP_NS


def paired_by_index(args: argparse.Namespace) -> bool:
    """Both files KITTI and no times for either: row i of the reference is row i of the estimate."""
    return (
        args.ref_format == "kitti"
        and args.est_format == "kitti"
        and args.times is None
        and args.ref_times is None
        and args.est_times is None
    )


def load_pair(
    args: argparse.Namespace,
    ref_path: Path,
    est_path: Path,
    name: str | None = None,
    *,
    ref_times: IntArray | None = None,
    est_times: IntArray | None = None,
) -> tuple[Trajectory, Trajectory]:
    """Reference and estimate of one sequence, with their KITTI times resolved."""
    if paired_by_index(args):
        ref = _load(ref_path, "kitti", index_times(ref_path), duplicates=args.duplicate_stamps)
        est = _load(est_path, "kitti", index_times(est_path), duplicates=args.duplicate_stamps)
        if len(ref) != len(est):
            raise UserError(
                f"{est_path}: {len(est)} poses but the reference {ref_path} has {len(ref)}: KITTI files "
                "without times are paired row by row, so both must have the same number of poses "
                "(or give --times)"
            )
        return ref, est
    ref_file, est_file = _ref_times(args), _est_times(args)
    if ref_times is None and args.ref_format == "kitti":
        ref_times = _times_for(ref_file, name)
    if est_times is None and args.est_format == "kitti":
        est_times = _times_for(est_file, name)
    ref = _load(
        ref_path,
        args.ref_format,
        ref_times,
        duplicates=args.duplicate_stamps,
        times_source=str(ref_file) if ref_file is not None else None,
    )
    est = _load(
        est_path,
        args.est_format,
        est_times,
        duplicates=args.duplicate_stamps,
        times_source=str(est_file) if est_file is not None else None,
    )
    return ref, est


def _ref_times(args: argparse.Namespace) -> Path | None:
    return args.ref_times if args.ref_times is not None else args.times


def _est_times(args: argparse.Namespace) -> Path | None:
    return args.est_times if args.est_times is not None else args.times


def _write_plot(evaluation: TrajectoryEvaluation, path: Path, title: str) -> None:
    from app.plots.trajectory import plot_evaluation

    try:
        plot_evaluation(evaluation, path, title=title)
    except OSError as exc:
        raise UserError(f"{path}: cannot write plot: {exc.strerror or exc}") from None


def _print_json(obj: dict[str, Any], out: TextIO) -> None:
    from app.scoring.json_safe import json_safe

    out.write(json.dumps(json_safe(obj), indent=2, allow_nan=False))
    out.write("\n")


# ---------------------------------------------------------------------------------------------
# evaluate


def _keep_freed_memory() -> None:
    """Ask glibc to serve large blocks from the heap and keep freed memory (mallopt).

    Parsing a 10^6-pose file allocates a few 100 MB buffers one after the other; by default each
    is a fresh mmap whose pages fault in one by one (about half the run time on a VM). Reusing the
    heap halves the page faults. A no-op where glibc is absent; the numbers do not depend on it.
    """
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return
    m_trim_threshold, m_top_pad, m_mmap_threshold = -1, -2, -3
    libc.mallopt(m_mmap_threshold, 1 << 30)
    libc.mallopt(m_trim_threshold, 1 << 30)
    libc.mallopt(m_top_pad, 64 << 20)


def run_evaluate(args: argparse.Namespace) -> int:
    from app.scoring.evaluation import evaluate_trajectory

    _keep_freed_memory()
    by_index = paired_by_index(args)
    options = options_from_args(args, paired_by_index=by_index)
    ref, est = load_pair(args, args.ref, args.est)
    evaluation = evaluate_trajectory(ref, est, options)
    if args.plot is not None:
        _write_plot(evaluation, args.plot, title=args.est.name)
    if args.json:
        _print_json({**evaluation.to_dict(), "pairing": PAIRING[by_index]}, sys.stdout)
    else:
        sys.stdout.write(
            format_evaluation(
                evaluation, ref_name=str(args.ref), est_name=str(args.est), paired_by_index=by_index
            )
        )
    return 0


#: The JSON's "pairing": how reference and estimate poses were put together.
PAIRING = {False: "time", True: "index"}


def _fmt(value: float | None, digits: int = 4) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.{digits}f}"


def format_evaluation(
    evaluation: TrajectoryEvaluation, *, ref_name: str, est_name: str, paired_by_index: bool = False
) -> str:
    """The readable table of `drivebench evaluate`."""
    import numpy as np

    e = evaluation
    o = e.options
    a = e.alignment
    yaw_deg = math.degrees(math.atan2(a.rotation[1, 0], a.rotation[0, 0]))
    tilt_deg = math.degrees(math.acos(max(-1.0, min(1.0, float(a.rotation[2, 2])))))
    t = np.array2string(a.translation, precision=3, suppress_small=True)
    lines = [
        f"drivebench evaluate (scorer {e.scorer_version})",
        f"  reference   {ref_name}: {e.n_ref} poses",
        f"  estimate    {est_name}: {e.n_est} poses",
        (
            f"  matched     {e.matched} pairs, coverage {100 * e.coverage:.1f} % "
            "(paired by index: KITTI files without times, row i with row i)"
            if paired_by_index
            else f"  matched     {e.matched} pairs, coverage {100 * e.coverage:.1f} % "
            f"({o.association.value}, max diff {o.max_diff_s:g} s, offset {o.offset_s:g} s)"
        ),
        f"  alignment   {a.method.value}: scale {a.scale:.6f}, yaw {yaw_deg:.3f} deg, "
        f"tilt {tilt_deg:.3f} deg, translation {t} m",
        *(
            [f"  z tilt      median {a.z_tilt_median_deg:.3f} deg (up axis: reference vs aligned)"]
            if a.z_tilt_median_deg is not None
            else []
        ),
        f"  length      ref {e.length_ref_m:.3f} m : est {e.length_est_m:.3f} m",
        "",
        f"  {'':22}{'rmse':>10}{'mean':>10}{'median':>10}{'std':>10}{'min':>10}{'max':>10}{'n':>9}",
    ]
    rpe_label = f"({o.rpe_delta:g} {o.rpe_unit.value}, {o.rpe_pairs.value}, from {o.rpe_pairs_from.value})"
    for label, stats in (
        ("ATE trans (m)", e.ate_trans),
        ("ATE rot (deg)", e.ate_rot_deg),
        ("RPE trans (m)", e.rpe.trans),
        ("RPE rot (deg)", e.rpe.rot_deg),
    ):
        values = "".join(
            f"{_fmt(v):>10}" for v in (stats.rmse, stats.mean, stats.median, stats.std, stats.min, stats.max)
        )
        lines.append(f"  {label:22}{values}{stats.n:>9}")
    lines.append(f"  RPE pairs {rpe_label}")
    lines += ["", f"  {'drift length (m)':22}{'segments':>10}{'t_err (%)':>12}{'r_err (deg/m)':>15}"]
    for entry in e.drift.per_length:
        lines.append(
            f"  {entry.length_m:<22g}{entry.segments:>10}{_fmt(entry.t_err_pct, 3):>12}"
            f"{_fmt(entry.r_err_deg_per_m, 5):>15}"
        )
    segments = int(e.drift.segment_t_err.size)
    lines.append(
        f"  {'all':22}{segments:>10}{_fmt(e.drift.t_err_pct, 3):>12}{_fmt(e.drift.r_err_deg_per_m, 5):>15}"
    )
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# evaluate-dir


def _trajectory_files(directory: Path) -> dict[str, Path]:
    if not directory.is_dir():
        raise UserError(f"{directory}: not a directory")
    files: dict[str, Path] = {}
    for path in sorted(directory.iterdir()):
        if path.name.startswith(".") or not path.is_file() or path.suffix.lower() not in TRAJECTORY_SUFFIXES:
            continue
        if path.stem in files:
            raise UserError(
                f"{directory}: two files for sequence {path.stem!r}: {files[path.stem].name}, {path.name}"
            )
        files[path.stem] = path
    return files


class Progress:
    """A one-line progress bar on a terminal stream; silent when the stream is not a TTY."""

    def __init__(self, total: int, stream: TextIO, label: str = "evaluating") -> None:
        self.total = total
        self.stream = stream
        self.label = label
        self.enabled = bool(getattr(stream, "isatty", lambda: False)())
        self.start = time.monotonic()

    def show(self, done: int, current: str) -> None:
        if not self.enabled or self.total == 0:
            return
        width = 24
        filled = round(width * done / self.total)
        elapsed = time.monotonic() - self.start
        bar = "#" * filled + "." * (width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{self.total} {elapsed:5.1f}s {current[:40]:<40}")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.total:
            self.stream.write("\r" + " " * 100 + "\r")
            self.stream.flush()

    def wrap(self, items: Sequence[T], name: Any) -> Iterator[T]:
        for k, item in enumerate(items):
            self.show(k, str(name(item)))
            yield item
        self.show(len(items), "")
        self.close()


@dataclass(frozen=True)
class Sequence_:
    """One sequence of `evaluate-dir`: its reference file and, from a benchmark folder, the
    session's image timestamps (the times of KITTI estimates, as on the server)."""

    reference: Path
    image_times: Path | None = None


def _references(ref_dir: Path) -> tuple[dict[str, Sequence_], dict[str, str]]:
    """Sequences of REF_DIR by name, and those that cannot be evaluated with the reason.

    A benchmark folder (with benchmark.yaml, from `dataset generate` or `export-public`) gives one
    sequence per session, named as in a submission archive (`<location>__<session>`), with its
    groundtruth.txt; a session without ground truth in this copy is skipped. Any other directory
    gives one sequence per trajectory file."""
    from app.benchmarks.folder import BENCHMARK_FILE

    if not (ref_dir / BENCHMARK_FILE).is_file():
        return {name: Sequence_(path) for name, path in _trajectory_files(ref_dir).items()}, {}
    from app.benchmarks.errors import BenchmarkError
    from app.benchmarks.folder import read_benchmark
    from app.benchmarks.naming import session_to_filename

    try:
        folder = read_benchmark(ref_dir)
    except BenchmarkError as exc:
        raise UserError(str(exc)) from None
    refs: dict[str, Sequence_] = {}
    skipped: dict[str, str] = {}
    for session in folder.sessions:
        name = session_to_filename(session.name).removesuffix(".txt")
        files = folder.files(session.name)
        if files.groundtruth is None:
            why = "hidden in this copy" if session.groundtruth else "the session has no lidar reference"
            skipped[name] = f"no ground truth ({why})"
        else:
            refs[name] = Sequence_(files.groundtruth, files.image_timestamps)
    return refs, skipped


def run_evaluate_dir(args: argparse.Namespace) -> int:
    from app.scoring import SCORER_VERSION
    from app.scoring.errors import ScoringError
    from app.scoring.evaluation import evaluate_trajectory, pool_evaluations
    from app.scoring.formats import read_timestamps

    _keep_freed_memory()
    by_index = paired_by_index(args)
    options = options_from_args(args, paired_by_index=by_index)
    refs, skipped = _references(args.ref_dir)
    ests = _trajectory_files(args.est_dir)
    if not refs and not skipped:
        raise UserError(f"{args.ref_dir}: no trajectory files (*.txt, *.csv) and no benchmark.yaml")
    if args.plot is not None:
        args.plot.mkdir(parents=True, exist_ok=True)

    results: dict[str, TrajectoryEvaluation] = {}
    errors: dict[str, str] = {}
    names = sorted(refs)
    for name in names:
        if name not in ests:
            skipped[name] = f"no estimate file {name}.txt in {args.est_dir}"
    todo = [name for name in names if name in ests]
    for name in Progress(len(todo), sys.stderr).wrap(todo, lambda n: n):
        sequence = refs[name]
        try:
            # a benchmark's KITTI estimate is stamped with the session's image times, as on the server
            est_times = (
                read_timestamps(sequence.image_times)
                if sequence.image_times is not None
                and args.est_format == "kitti"
                and _est_times(args) is None
                else None
            )
            if est_times is not None:
                ref = _load(sequence.reference, args.ref_format, None, duplicates=args.duplicate_stamps)
                est = _load(ests[name], "kitti", est_times, duplicates=args.duplicate_stamps)
            else:
                ref, est = load_pair(args, sequence.reference, ests[name], name)
            evaluation = evaluate_trajectory(ref, est, options)
        except (ScoringError, UserError) as exc:
            errors[name] = str(exc)
            continue
        results[name] = evaluation
        if args.plot is not None:
            _write_plot(evaluation, args.plot / f"{name}.png", title=name)
    unmatched = sorted(set(ests) - set(refs) - set(skipped))

    sequences: dict[str, Any] = {}
    for name in todo:
        sequences[name] = results[name].to_dict() if name in results else {"error": errors[name]}
    aggregate = pool_evaluations([results[name] for name in todo if name in results])
    aggregate["failed"] = len(errors)
    aggregate["skipped"] = len(skipped)
    aggregate["complete"] = not errors and not skipped
    report: dict[str, Any] = {
        "scorer_version": SCORER_VERSION,
        "pairing": PAIRING[by_index],
        "sequences": sequences,
        "aggregate": aggregate,
        "skipped": dict(sorted(skipped.items())),
    }
    if unmatched:
        report["unmatched_estimates"] = unmatched
    if args.json:
        _print_json(report, sys.stdout)
    else:
        sys.stdout.write(format_directory(results, errors, aggregate, unmatched, todo, skipped))
    if not results:
        if not todo:
            raise UserError(
                f"no sequence has both a reference in {args.ref_dir} and an estimate in {args.est_dir} "
                f"({len(skipped)} skipped); estimates are named like the references "
                "(<location>__<session>.txt for a benchmark folder)"
            )
        raise UserError(f"no sequence could be scored ({len(errors)} failed); see the report above")
    return 1 if errors else 0


def format_directory(
    results: dict[str, TrajectoryEvaluation],
    errors: dict[str, str],
    aggregate: dict[str, Any],
    unmatched: Iterable[str],
    names: Sequence[str],
    skipped: dict[str, str] | None = None,
) -> str:
    skipped = skipped or {}
    width = max([len(n) for n in [*names, *skipped]] + [8])
    head = (
        f"{'sequence':<{width}}  {'matched':>8} {'cover%':>7} {'ATE rmse':>9} {'RPE t':>9} {'RPE r':>8} "
        f"{'t_err%':>7} {'r_err':>8} {'L_ref':>9} {'L_est':>9}"
    )
    lines = [head, "-" * len(head)]
    for name in names:
        if name in errors:
            lines.append(f"{name:<{width}}  FAILED: {errors[name]}")
            continue
        e = results[name]
        lines.append(
            f"{name:<{width}}  {e.matched:>8} {100 * e.coverage:>7.1f} {_fmt(e.ate_trans.rmse):>9} "
            f"{_fmt(e.rpe.trans.rmse):>9} {_fmt(e.rpe.rot_deg.rmse, 3):>8} {_fmt(e.drift.t_err_pct, 3):>7} "
            f"{_fmt(e.drift.r_err_deg_per_m, 5):>8} {e.length_ref_m:>9.1f} {e.length_est_m:>9.1f}"
        )
    for name in sorted(skipped):
        lines.append(f"{name:<{width}}  skipped: {skipped[name]}")
    if results:
        drift = aggregate["drift"]
        ate = aggregate["ate"]
        lines += [
            "-" * len(head),
            f"{len(results)} scored, {len(errors)} failed, {len(skipped)} skipped; "
            f"pooled drift t_err {_fmt(drift['t_err_pct'], 3)} %, "
            f"r_err {_fmt(drift['r_err_deg_per_m'], 5)} deg/m; ATE rmse mean {_fmt(ate['rmse_mean'])} m, "
            f"median {_fmt(ate['rmse_median'])} m",
        ]
    extra = list(unmatched)
    if extra:
        lines.append(f"estimate files without a reference (ignored): {', '.join(extra)}")
    return "\n".join(lines) + "\n"
