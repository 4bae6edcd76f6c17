"""`drivebench placerec REF LOC`: the §9 JSON object, the table, options, and bad input -> exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.cli import main
from app.scoring.formats import format_timestamps, write_trajectory
from app.scoring.geometry import R_C_CP, T_C_CP, rot_z
from app.scoring.placerec import PlaceRecOptions, evaluate_place_recognition
from app.scoring.trajectory import Trajectory
from tests.scoring.test_placerec_odometry import simulate_test_session

S = 1_000_000_000
KEYS = [
    "mode",
    "n_p",
    "n_fp",
    "n_tp",
    "n_tp_per_m",
    "n_tp_per_s",
    "s_prf",
    "interval_m",
    "length_m",
    "duration_s",
    "weights",
    "recall",
]


def _session(tmp_path: Path) -> tuple[Path, Path, Trajectory, Trajectory]:
    """A straight 1 m/s reference at 10 Hz over 30 s, localizations at 1 Hz in a rotated map
    frame, one of them 5 m off (a gross outlier)."""
    t = 1_537_000_000 * S + np.arange(300) * (S // 10)
    x = np.arange(300) * 0.1
    R_WC = rot_z(np.zeros(300)) @ R_C_CP.T
    ref = Trajectory.create(
        t, np.column_stack([x, np.zeros(300), np.zeros(300)]), Rotation.from_matrix(R_WC).as_quat()
    )
    idx = np.arange(0, 300, 10)
    R_GW = rot_z(np.array([1.0]))[0]
    p_G = ref.positions[idx] @ R_GW.T + [3.0, 4.0, 0.0]
    p_G[12] += [0.0, 5.0, 0.0]
    loc = Trajectory.create(t[idx], p_G, Rotation.from_matrix(R_GW @ R_WC[idx]).as_quat())
    ref_path, loc_path = tmp_path / "groundtruth.txt", tmp_path / "loc.txt"
    write_trajectory(ref_path, ref, "tum")
    write_trajectory(loc_path, loc, "tum")
    return ref_path, loc_path, ref, loc


def test_json_is_exactly_the_design_object(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ref_path, loc_path, ref, loc = _session(tmp_path)
    assert main(["placerec", str(ref_path), str(loc_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out) == KEYS
    assert out["mode"] == "paper" and out["n_p"] == 30 and out["n_fp"] == 1.0 and out["n_tp"] == 29.0
    assert out["interval_m"] == 5.0
    assert out["length_m"] == pytest.approx(29.9, rel=1e-12)
    assert out["duration_s"] == pytest.approx(29.9, rel=1e-15)
    assert out["n_tp_per_m"] == pytest.approx(29.0 / 29.9, rel=1e-12)
    assert out["weights"][11:14] == [0.5, 1.0, 0.5]
    assert out["recall"]["thresholds"] == [[0.25, 2.0], [0.5, 5.0], [5.0, 10.0]]
    assert out["recall"]["queries"] == 30
    assert out["recall"]["percent"] == pytest.approx([100 * 29 / 30] * 2 + [100.0])  # 5 m off is within 5 m
    # the same numbers as the library call
    direct = evaluate_place_recognition(ref, loc).to_dict()
    assert out == json.loads(json.dumps(direct))


def _as_odometry_file(ref: Trajectory, path: Path) -> Path:
    """Write `ref` (z-up world taken as Cp(t0)) as odometry.txt stores it: T_C(t0)C = T_C_Cp T_Cp0_C."""
    write_trajectory(path, Trajectory.from_poses(ref.t_ns, T_C_CP[None] @ ref.poses()), "tum")
    return path


def test_options_reach_the_scorer(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, loc_path, ref, loc = _session(tmp_path)
    odo_path = _as_odometry_file(ref, tmp_path / "odometry.txt")
    args = ["placerec", str(odo_path), str(loc_path), "--json", "--mode", "strict", "--interval-m", "2.5"]
    assert main([*args, "--gravity-deg", "10", "--reference-kind", "odometry"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mode"] == "strict" and out["interval_m"] == 2.5 and out["recall"] is None
    expected = evaluate_place_recognition(
        ref,
        loc,
        PlaceRecOptions(mode="strict", interval_m=2.5, gravity_deg=10.0),  # type: ignore[arg-type]
        reference_is_ground_truth=False,
    )
    assert expected.n_fp == 1.0 and expected.s_prf is not None  # the 5 m outlier, nothing else
    assert out["n_fp"] == expected.n_fp and out["s_prf"] == pytest.approx(expected.s_prf, rel=1e-12)
    assert out["weights"] == pytest.approx(expected.weights.tolist(), abs=0.0)


def test_odometry_reference_is_the_sessions_odometry_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """REF = a simulated session's odometry.txt (T_C(t0)C, z forward); clean localizations (the
    true camera poses in the floor frame, z up) at 1 Hz: every one passes the gravity check."""
    sim = simulate_test_session("B2_F1/2018-09-21_14-46-46", 60.0, seed=3)
    odometry = Trajectory.from_poses(sim.t_ns, sim.odometry)
    idx = np.arange(0, sim.t_ns.shape[0], 10)
    loc = Trajectory.from_poses(sim.t_ns[idx], sim.T_FC[idx])
    odo_path, loc_path = tmp_path / "odometry.txt", tmp_path / "loc.txt"
    write_trajectory(odo_path, odometry, "tum")
    write_trajectory(loc_path, loc, "tum")
    assert main(["placerec", str(odo_path), str(loc_path), "--json", "--reference-kind", "odometry"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_p"] == 77 and out["n_fp"] == 0.0 and out["n_tp"] == 77.0
    assert out["weights"] == [0.0] * 77
    assert out["length_m"] == pytest.approx(odometry.path_length_m(), rel=1e-9)
    assert out["recall"] is None


def test_query_times_file_is_subsampled_to_one_hertz(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref_path, loc_path, ref, _ = _session(tmp_path)
    frames = tmp_path / "image_timestamps.txt"
    frames.write_text(format_timestamps(ref.t_ns[:100]), encoding="utf-8")  # 10 s of 10 Hz frames
    assert main(["placerec", str(ref_path), str(loc_path), "--json", "--query-times", str(frames)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["recall"]["queries"] == 10
    assert out["recall"]["percent"] == [100.0, 100.0, 100.0]


def test_table_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ref_path, loc_path, _, _ = _session(tmp_path)
    assert main(["placerec", str(ref_path), str(loc_path)]) == 0
    out = capsys.readouterr().out
    assert "place recognition (paper mode)" in out
    assert "outliers N_fp" in out and "failed pairs 2 of 29" in out
    assert "recall (0.25 m, 2°)" in out and "96.7 %" in out
    assert "T_WG" not in out


def test_table_says_why_t_wg_was_not_estimated(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ref_path, _, _, loc = _session(tmp_path)
    two = tmp_path / "two.txt"
    write_trajectory(two, loc.subset(np.array([0, 1])), "tum")
    assert main(["placerec", str(ref_path), str(two)]) == 0
    out = capsys.readouterr().out
    assert "0.0 %  (0 of 30)" in out and "query frames answered  2 of 30" in out
    assert "not estimated: only 2 localization(s) agree on it, the minimum consensus is 3" in out


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        ("1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0\n", "loc.txt:2"),
        ("1.0 0 0 0 0 0 0 1\nabc 0 0 0 0 0 0 1\n", "loc.txt:2"),
        ("2.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n", "loc.txt:2"),
    ],
)
def test_bad_localization_file_is_one_error_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, expected: str
) -> None:
    ref_path, loc_path, _, _ = _session(tmp_path)
    loc_path.write_text(content, encoding="utf-8")
    assert main(["placerec", str(ref_path), str(loc_path), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0]


def test_unusable_reference_and_missing_files_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref_path, loc_path, _, _ = _session(tmp_path)
    one = tmp_path / "one.txt"
    one.write_text("1.0 0 0 0 0 0 0 1\n", encoding="utf-8")
    assert main(["placerec", str(one), str(loc_path)]) == 2
    assert "at least 2 poses" in capsys.readouterr().err
    assert main(["placerec", str(tmp_path / "missing.txt"), str(loc_path)]) == 2
    assert "missing.txt" in capsys.readouterr().err
    assert main(["placerec", str(ref_path), str(loc_path), "--loc-format", "kitti"]) == 2
    assert "--loc-times" in capsys.readouterr().err
    assert (
        main(["placerec", str(ref_path), str(loc_path), "--reference-kind", "odometry", "--query-times", "x"])
        == 2
    )
    assert capsys.readouterr().err.startswith("error: --query-times")


GRAVITY_MESSAGE = "argument --gravity-deg: the gravity threshold must be strictly between 0 and 180"


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (["--interval-m", "1e-300"], "argument --interval-m: the s_PRF bin length must be at least 0.01 m"),
        (["--interval-m", "0.0099"], "argument --interval-m: the s_PRF bin length must be at least 0.01 m"),
        (["--interval-m", "0"], "argument --interval-m: the s_PRF bin length must be at least 0.01 m"),
        (["--interval-m", "inf"], "argument --interval-m: expected a finite number, got 'inf'"),
        (["--interval-m", "five"], "argument --interval-m: expected a number, got 'five'"),
        (["--gravity-deg", "0"], GRAVITY_MESSAGE),
        (["--gravity-deg", "180"], GRAVITY_MESSAGE),
        (["--gravity-deg", "-5"], GRAVITY_MESSAGE),
        (["--gravity-deg", "nan"], "argument --gravity-deg: expected a finite number, got 'nan'"),
        (["--mode", "loose"], "argument --mode: invalid choice: 'loose'"),
    ],
)
def test_bad_option_values_are_rejected_by_the_parser(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bad: list[str], message: str
) -> None:
    ref_path, loc_path, _, _ = _session(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["placerec", str(ref_path), str(loc_path), *bad])
    assert exc.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == "" and message in captured.err and "Traceback" not in captured.err


def test_the_smallest_bin_length_and_widest_gravity_threshold_are_accepted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref_path, loc_path, ref, loc = _session(tmp_path)
    args = ["placerec", str(ref_path), str(loc_path), "--json", "--interval-m", "0.01"]
    assert main([*args, "--gravity-deg", "179.9"]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = evaluate_place_recognition(ref, loc, PlaceRecOptions(interval_m=0.01, gravity_deg=179.9))
    assert out["interval_m"] == 0.01 and out["s_prf"] == pytest.approx(expected.s_prf, rel=1e-12)
    assert len(expected.figure.bin_counts) == 2990  # ceil(29.9 m / 1 cm)


def test_a_localization_file_without_poses_means_nothing_was_localized(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref_path, loc_path, _, _ = _session(tmp_path)
    loc_path.write_text("# timestamp tx ty tz qx qy qz qw\n\n", encoding="utf-8")
    assert main(["placerec", str(ref_path), str(loc_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["n_p"], out["n_fp"], out["n_tp"], out["s_prf"], out["weights"]) == (0, 0.0, 0.0, None, [])
    assert out["recall"]["percent"] == [0.0, 0.0, 0.0] and out["recall"]["queries"] == 30
    assert main(["placerec", str(ref_path), str(loc_path)]) == 0
    table = capsys.readouterr().out
    assert "n/a (no localizations)" in table
    # the table shows the recall lines too, as --json does
    assert "recall (0.25 m, 2°)    0.0 %  (0 of 30)" in table and "query frames answered  0 of 30" in table
