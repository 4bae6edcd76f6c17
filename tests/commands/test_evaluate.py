"""`drivebench evaluate` and `evaluate-dir` through app.cli.main: output, JSON, plots, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.commands.evaluate import Progress
from app.scoring.evaluation import evaluate_trajectory
from app.scoring.formats import format_timestamps, read_trajectory, write_trajectory
from app.scoring.options import EvaluationOptions
from app.scoring.trajectory import Trajectory
from tests.scoring.trajgen import estimate_of, ground_truth


@pytest.fixture
def pair(tmp_path: Path) -> tuple[Path, Path]:
    gt = ground_truth(900, seed=1)
    write_trajectory(tmp_path / "gt.txt", gt)
    write_trajectory(tmp_path / "est.txt", estimate_of(gt, seed=2))
    return tmp_path / "gt.txt", tmp_path / "est.txt"


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_evaluate_prints_a_table(pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["evaluate", str(pair[0]), str(pair[1])], capsys)
    assert code == 0 and err == ""
    assert "ATE trans (m)" in out and "RPE rot (deg)" in out and "drift length (m)" in out
    assert "posyaw" in out and "900 pairs, coverage 100.0 %" in out
    tilt = json.loads(run(["evaluate", str(pair[0]), str(pair[1]), "--json"], capsys)[1])["alignment"]
    assert f"  z tilt      median {tilt['z_tilt_median_deg']:.3f} deg (up axis: reference vs aligned)" in out


def test_evaluate_json_equals_the_library_result(
    pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["--align", "se3", "--rpe-delta", "5", "--rpe-unit", "m", "--rpe-pairs", "consecutive"]
    args += [
        "--drift-lengths",
        "10,25",
        "--max-diff",
        "0.01",
        "--association",
        "nearest",
        "--offset",
        "0.001",
    ]
    code, out, _ = run(["evaluate", str(pair[0]), str(pair[1]), *args, "--json"], capsys)
    assert code == 0
    got = json.loads(out)
    options = EvaluationOptions(
        align="se3",  # type: ignore[arg-type]
        rpe_delta=5.0,
        rpe_unit="m",  # type: ignore[arg-type]
        rpe_pairs="consecutive",  # type: ignore[arg-type]
        drift_lengths_m=(10.0, 25.0),
        max_diff_s=0.01,
        association="nearest",  # type: ignore[arg-type]
        offset_s=0.001,
    )
    expected = evaluate_trajectory(read_trajectory(pair[0]), read_trajectory(pair[1]), options).to_dict()
    assert got.pop("pairing") == "time"  # poses associated by time, not by index
    assert got == json.loads(json.dumps(expected))
    assert got["drift"]["lengths_m"] == [10.0, 25.0]


def test_evaluate_writes_a_plot(
    pair: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "fig.png"
    code, _, _ = run(["evaluate", str(pair[0]), str(pair[1]), "--plot", str(target), "--json"], capsys)
    assert code == 0
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_evaluate_kitti_with_times(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gt = ground_truth(400, seed=3)
    est = estimate_of(gt, seed=4, jitter_ns=0)
    write_trajectory(tmp_path / "gt.txt", gt, "kitti")
    write_trajectory(tmp_path / "est.txt", est, "kitti")
    (tmp_path / "times.txt").write_text(format_timestamps(gt.t_ns))
    base = ["evaluate", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"), "--ref-format", "kitti"]
    code, out, _ = run(
        [*base, "--est-format", "kitti", "--times", str(tmp_path / "times.txt"), "--json"], capsys
    )
    assert code == 0 and json.loads(out)["matched"] == 400
    # a KITTI estimate against a TUM reference needs its times
    write_trajectory(tmp_path / "gt_tum.txt", gt)
    code, _, err = run(
        ["evaluate", str(tmp_path / "gt_tum.txt"), str(tmp_path / "est.txt"), "--est-format", "kitti"], capsys
    )
    assert code == 2 and err.startswith("error: ") and "--times" in err


def test_bad_input_is_one_error_line_and_exit_2(
    tmp_path: Path, pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("# header\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n")
    code, out, err = run(["evaluate", str(pair[0]), str(bad)], capsys)
    assert code == 2 and out == ""
    assert err == f"error: {bad}:3: expected 8 columns, found 7\n"
    code, _, err = run(["evaluate", str(pair[0]), str(tmp_path / "nope.txt")], capsys)
    assert code == 2 and err == f"error: {tmp_path / 'nope.txt'}: no such file\n"
    code, _, err = run(["evaluate", str(pair[0]), str(pair[1]), "--plot", str(tmp_path / "x.gif")], capsys)
    assert code == 2 and "plot format 'gif' not supported" in err


def test_no_temporal_overlap_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gt = ground_truth(50, seed=5)
    write_trajectory(tmp_path / "gt.txt", gt)
    write_trajectory(tmp_path / "late.txt", Trajectory.create(gt.t_ns + 10**12, gt.positions, gt.quat_xyzw))
    code, _, err = run(["evaluate", str(tmp_path / "gt.txt"), str(tmp_path / "late.txt")], capsys)
    assert code == 2 and err.startswith("error: no estimate pose within 0.02 s")


def test_bad_option_values_are_argparse_errors(
    pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    for extra in (["--align", "affine"], ["--drift-lengths", "10,x"], ["--max-diff", "nan"]):
        with pytest.raises(SystemExit) as info:
            main(["evaluate", str(pair[0]), str(pair[1]), *extra])
        assert info.value.code == 2
    capsys.readouterr()


@pytest.mark.parametrize(
    ("extra", "problem"),
    [
        (["--offset", "1e30"], "argument --offset: must be within ±1e+06 s, got '1e30'"),
        (["--offset", "-1000001"], "argument --offset: must be within ±1e+06 s"),
        (["--max-diff", "1e30"], "argument --max-diff: must be in [0, 1000] s, got '1e30'"),
        (["--max-diff", "-0.1"], "argument --max-diff: must be in [0, 1000] s"),
        (["--rpe-delta", "1e30"], "argument --rpe-delta: must be in (0, 1e+07], got '1e30'"),
        (["--rpe-delta", "1e30", "--rpe-unit", "f"], "argument --rpe-delta: must be in (0, 1e+07]"),
        (["--rpe-delta", "0"], "argument --rpe-delta: must be in (0, 1e+07]"),
        (
            ["--drift-lengths", "10,1e30"],
            "argument --drift-lengths: lengths must be positive numbers up to 1e+06 m",
        ),
    ],
)
def test_out_of_range_option_values_are_argparse_errors_not_tracebacks(
    pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str], extra: list[str], problem: str
) -> None:
    # each of these used to end in an OverflowError traceback
    with pytest.raises(SystemExit) as info:
        main(["evaluate", str(pair[0]), str(pair[1]), *extra])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: drivebench evaluate: ") and err.count("\n") == 1 and problem in err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--rpe-delta", "1e-12"],
            "option rpe_delta: 1e-12 s is below 1 ns, the resolution of timestamps",
        ),
        (
            ["--rpe-delta", "2.5", "--rpe-unit", "f"],
            "option rpe_delta: must be a whole number of frames, got 2.5",
        ),
    ],
)
def test_rpe_delta_the_unit_rules_out_is_one_error_line(
    pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    code, out, err = run(["evaluate", str(pair[0]), str(pair[1]), *extra], capsys)
    assert code == 2 and out == "" and err == f"error: {message}\n"


def test_rpe_delta_below_the_sampling_says_larger(
    pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(["evaluate", str(pair[0]), str(pair[1]), "--rpe-delta", "1e-6"], capsys)
    assert code == 2 and err.startswith("error: RPE: no pose pair 1e-06 s apart")
    assert err.endswith("choose a larger --rpe-delta\n")


def test_limits_of_the_option_ranges_are_accepted(
    pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(
        [
            "evaluate",
            str(pair[0]),
            str(pair[1]),
            "--max-diff",
            "1000",
            "--rpe-delta",
            "1",
            "--rpe-unit",
            "f",
            "--json",
        ],
        capsys,
    )
    assert code == 0 and json.loads(out)["rpe"]["delta"] == 1.0


def make_dirs(tmp_path: Path) -> tuple[Path, Path]:
    ref_dir, est_dir = tmp_path / "ref", tmp_path / "est"
    ref_dir.mkdir()
    est_dir.mkdir()
    for k, name in enumerate(["B2_F1__2019-05-01", "B6_B1__2019-06-01", "lvdi_F1__2019-07-01"]):
        gt = ground_truth(500 + 200 * k, seed=10 + k)
        write_trajectory(ref_dir / f"{name}.txt", gt)
        if k < 2:
            write_trajectory(est_dir / f"{name}.txt", estimate_of(gt, seed=20 + k))
    (est_dir / "extra.txt").write_text("1 0 0 0 0 0 0 1\n")
    return ref_dir, est_dir


def test_evaluate_dir_json_reports_missing_and_pools_the_rest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref_dir, est_dir = make_dirs(tmp_path)
    code, out, err = run(["evaluate-dir", str(ref_dir), str(est_dir), "--json"], capsys)
    assert code == 0  # one sequence has no estimate: skipped, not failed
    assert err == ""  # no progress bar when stderr is not a terminal
    report = json.loads(out)
    assert set(report) == {
        "scorer_version",
        "pairing",
        "sequences",
        "aggregate",
        "skipped",
        "unmatched_estimates",
    }
    seqs = report["sequences"]
    assert (
        "lvdi_F1__2019-07-01" not in seqs and "no estimate file" in report["skipped"]["lvdi_F1__2019-07-01"]
    )
    assert seqs["B2_F1__2019-05-01"]["matched"] == 500
    agg = report["aggregate"]
    assert agg["sequences"] == 2 and agg["failed"] == 0 and agg["skipped"] == 1 and agg["complete"] is False
    assert report["unmatched_estimates"] == ["extra"]
    assert agg["ate"]["rmse_mean"] == pytest.approx(
        (
            seqs["B2_F1__2019-05-01"]["ate"]["trans"]["rmse"]
            + seqs["B6_B1__2019-06-01"]["ate"]["trans"]["rmse"]
        )
        / 2
    )


def test_evaluate_dir_table_plots_and_unscorable_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref_dir, est_dir = make_dirs(tmp_path)
    (est_dir / "lvdi_F1__2019-07-01.txt").write_text("1 0 0 0 0 0 0 0\n")  # zero quaternion
    code, out, _ = run(
        ["evaluate-dir", str(ref_dir), str(est_dir), "--plot", str(tmp_path / "plots")], capsys
    )
    assert code == 1
    assert "lvdi_F1__2019-07-01  FAILED: " in out and ":1: zero quaternion" in out
    assert "2 scored, 1 failed, 0 skipped" in out
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == [
        "B2_F1__2019-05-01.png",
        "B6_B1__2019-06-01.png",
    ]


def test_evaluate_dir_all_scored_exits_0_and_nothing_scored_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref_dir, est_dir = make_dirs(tmp_path)
    (ref_dir / "lvdi_F1__2019-07-01.txt").unlink()
    code, _, _ = run(["evaluate-dir", str(ref_dir), str(est_dir), "--json"], capsys)
    assert code == 0
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, err = run(["evaluate-dir", str(ref_dir), str(empty)], capsys)
    assert code == 2 and err.startswith("error: no sequence has both a reference")
    code, _, err = run(["evaluate-dir", str(tmp_path / "missing"), str(est_dir)], capsys)
    assert code == 2 and "not a directory" in err


class FakeTTY:
    def __init__(self) -> None:
        self.text = ""

    def isatty(self) -> bool:
        return True

    def write(self, s: str) -> int:
        self.text += s
        return len(s)

    def flush(self) -> None:
        pass


def test_progress_bar_draws_on_a_terminal_only() -> None:
    tty = FakeTTY()
    items = list(Progress(3, tty).wrap(["a", "b", "c"], lambda x: x))  # type: ignore[arg-type]
    assert items == ["a", "b", "c"]
    assert "[########################] 3/3" in tty.text and "\r" in tty.text
    silent = FakeTTY()
    silent.isatty = lambda: False  # type: ignore[method-assign]
    list(Progress(3, silent).wrap(["a"], lambda x: x))  # type: ignore[arg-type]
    assert silent.text == ""


def test_euroc_estimate_against_tum_reference(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gt = ground_truth(300, seed=30)
    write_trajectory(tmp_path / "gt.txt", gt)
    write_trajectory(tmp_path / "est.csv", estimate_of(gt, seed=31), "euroc")
    code, out, _ = run(
        ["evaluate", str(tmp_path / "gt.txt"), str(tmp_path / "est.csv"), "--est-format", "euroc", "--json"],
        capsys,
    )
    assert code == 0 and json.loads(out)["matched"] == 300
    assert np.isfinite(json.loads(out)["ate"]["trans"]["rmse"])


def test_evaluate_dir_kitti_with_a_times_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref_dir, est_dir, times_dir = tmp_path / "ref", tmp_path / "est", tmp_path / "times"
    for d in (ref_dir, est_dir, times_dir):
        d.mkdir()
    for k, name in enumerate(["00", "01"]):
        gt = ground_truth(300, seed=40 + k)
        write_trajectory(ref_dir / f"{name}.txt", gt, "kitti")
        write_trajectory(est_dir / f"{name}.txt", estimate_of(gt, seed=50 + k, jitter_ns=0), "kitti")
        if k == 0:
            (times_dir / f"{name}.txt").write_text(format_timestamps(gt.t_ns))
        else:  # KITTI odometry layout: sequences/01/times.txt
            (times_dir / name).mkdir()
            (times_dir / name / "times.txt").write_text(format_timestamps(gt.t_ns))
    args = ["evaluate-dir", str(ref_dir), str(est_dir), "--ref-format", "kitti", "--est-format", "kitti"]
    code, out, _ = run([*args, "--times", str(times_dir), "--json"], capsys)
    assert code == 0
    assert {name: seq["matched"] for name, seq in json.loads(out)["sequences"].items()} == {
        "00": 300,
        "01": 300,
    }
