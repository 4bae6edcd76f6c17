"""Trajectory readers and writers (DESIGN.md §4.1): exact timestamps, every validation error with
file and line, the vectorised path agreeing with the line-by-line path, and round trips."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.scoring.errors import InvalidTrajectoryFile
from app.scoring.formats import (
    DuplicateStamps,
    TrajectoryFormat,
    format_timestamps,
    format_trajectory,
    parse_timestamps,
    parse_trajectory,
    read_timestamps,
    read_trajectory,
    reference,
    validation,
    write_trajectory,
)
from app.scoring.formats import fast as fast_reader
from app.scoring.formats import layout as layouts
from app.scoring.trajectory import Trajectory
from tests.scoring.trajgen import estimate_of, ground_truth

IDENTITY_TUM = "0 0 0 1"


def tum(*rows: str) -> str:
    return "".join(row + "\n" for row in rows)


def error_of(text: str | bytes, fmt: str = "tum", **kw: object) -> InvalidTrajectoryFile:
    with pytest.raises(InvalidTrajectoryFile) as info:
        parse_trajectory(text, fmt, source="run.txt", **kw)  # type: ignore[arg-type]
    return info.value


# --- exact timestamps -----------------------------------------------------------------------


def test_tum_timestamps_are_exact_nanoseconds_beyond_float_precision() -> None:
    traj = parse_trajectory(
        tum(f"1403636579.763555527 1 2 3 {IDENTITY_TUM}", f"1403636579.763555528 1 2 3 {IDENTITY_TUM}")
    )
    assert traj.t_ns.tolist() == [1403636579763555527, 1403636579763555528]
    assert traj.t_ns.dtype == np.int64


def test_short_fractions_are_padded_and_integers_accepted() -> None:
    rows = (f"5 0 0 0 {IDENTITY_TUM}", f"5.000001 0 0 0 {IDENTITY_TUM}", f"5.1 0 0 0 {IDENTITY_TUM}")
    traj = parse_trajectory(tum(*rows))
    assert traj.t_ns.tolist() == [5_000_000_000, 5_000_001_000, 5_100_000_000]


def test_more_than_nine_decimals_round_half_even_to_the_nanosecond() -> None:
    traj = parse_trajectory(tum(f"1.0000000005 0 0 0 {IDENTITY_TUM}", f"1.0000000015 0 0 0 {IDENTITY_TUM}"))
    assert traj.t_ns.tolist() == [1_000_000_000, 1_000_000_002]


def test_exponent_timestamps_are_exact() -> None:
    traj = parse_trajectory(tum(f"1.5e-1 0 0 0 {IDENTITY_TUM}", f"2E0 0 0 0 {IDENTITY_TUM}"))
    assert traj.t_ns.tolist() == [150_000_000, 2_000_000_000]


def test_euroc_drive_timestamps_are_exact() -> None:
    euroc = parse_trajectory(
        "#timestamp,p,q\n1403636579763555527,1,2,3,1,0,0,0\n1403636579813555527,1,2,3,1,0,0,0\n", "euroc"
    )
    assert euroc.t_ns.tolist() == [1403636579763555527, 1403636579813555527]
    drive = parse_trajectory("1403636579763555.527 1 2 3 1 0 0 0\n1403636579813555 1 2 3 1 0 0 0\n", "drive")
    assert drive.t_ns.tolist() == [1403636579763555527, 1403636579813555000]


def test_quaternion_orders_per_format() -> None:
    # 90 degrees about z: TUM writes x y z w, EuRoC and DRIVE write w x y z.
    s = 0.7071067811865476
    tum_traj = parse_trajectory(f"1 0 0 0 0 0 {s} {s}\n")
    euroc_traj = parse_trajectory(f"1000,0,0,0,{s},0,0,{s}\n", "euroc")
    drive_traj = parse_trajectory(f"1000 0 0 0 {s} 0 0 {s}\n", "drive")
    for traj in (tum_traj, euroc_traj, drive_traj):
        np.testing.assert_allclose(traj.quat_xyzw, [[0, 0, s, s]], atol=1e-15)


def test_euroc_ground_truth_with_extra_columns_and_header() -> None:
    header = "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], ...\n"
    row = (
        "{t},4.688,-1.786,0.783,0.534,-0.153,-0.827,-0.082,"
        "-0.027,0.033,-0.800,-0.003,0.021,0.078,-0.025,0.136,0.075\n"
    )
    traj = parse_trajectory(
        header + row.format(t=1403636580838555648) + row.format(t=1403636580843555328), "euroc"
    )
    assert len(traj) == 2
    np.testing.assert_allclose(traj.positions[0], [4.688, -1.786, 0.783])


def test_euroc_header_without_hash_is_skipped() -> None:
    traj = parse_trajectory(
        "timestamp,x,y,z,qw,qx,qy,qz\n1000,0,0,0,1,0,0,0\n2000000,0,0,0,1,0,0,0\n", "euroc"
    )
    assert traj.t_ns.tolist() == [1000, 2000000]


def test_comments_blank_lines_crlf_and_tabs() -> None:
    text = f"# header\r\n\r\n1\t0 0 0 {IDENTITY_TUM}  # trailing\r\n   \r\n2 0 0 0\t0 0 0 1\r\n"
    traj = parse_trajectory(text)
    assert traj.t_ns.tolist() == [1_000_000_000, 2_000_000_000]


def test_quaternion_within_tolerance_is_renormalised() -> None:
    traj = parse_trajectory(tum("1 0 0 0 0 0 0 1.0009"))
    assert np.linalg.norm(traj.quat_xyzw[0]) == pytest.approx(1.0, abs=1e-15)


# --- errors name file, line and problem --------------------------------------------------------

ERROR_CASES = [
    ("", None, "empty file"),
    ("# only a comment\n\n", None, "empty file"),
    (tum(f"1 0 0 0 {IDENTITY_TUM}", "2 0 0 0 0 0 1"), 2, "expected 8 columns, found 7"),
    (tum(f"1 0 0 0 {IDENTITY_TUM}", f"2 0 0 0 {IDENTITY_TUM} 9"), 2, "expected 8 columns, found 9"),
    (tum(f"1 0 0 0 {IDENTITY_TUM}", "2 0 0 zero 0 0 0 1"), 2, "column 4: 'zero' is not a number"),
    (tum(f"1 0 0 0 {IDENTITY_TUM}", "x 0 0 0 0 0 0 1"), 2, "not a finite decimal number"),
    (tum(f"1 0 0 0 {IDENTITY_TUM}", "2 0 nan 0 0 0 0 1"), 2, "NaN or infinite"),
    (tum(f"1 0 0 0 {IDENTITY_TUM}", "2 0 0 inf 0 0 0 1"), 2, "NaN or infinite"),
    (tum(f"1 0 0 0 {IDENTITY_TUM}", "2 0 0 0 0 0 0 0"), 2, "zero quaternion"),
    (
        tum(f"1 0 0 0 {IDENTITY_TUM}", "2 0 0 0 0 0 0 1.002"),
        2,
        "quaternion norm 1.002 is not within 0.001 of 1",
    ),
    (tum(f"1 0 0 0 {IDENTITY_TUM}", f"1 0 0 0 {IDENTITY_TUM}"), 2, "duplicate timestamp"),
    (
        tum(f"2 0 0 0 {IDENTITY_TUM}", f"3 0 0 0 {IDENTITY_TUM}", f"2.5 0 0 0 {IDENTITY_TUM}"),
        3,
        "decreasing timestamp",
    ),
    (tum(f"1403636579763555527 0 0 0 {IDENTITY_TUM}"), 1, "too large for seconds"),
    (
        tum(f"1000000 0 0 0 {IDENTITY_TUM}", f"1100000 0 0 0 {IDENTITY_TUM}"),
        2,
        "look like microseconds or nanoseconds",
    ),
]


@pytest.mark.parametrize(("text", "line", "problem"), ERROR_CASES)
def test_tum_errors_name_file_line_and_problem(text: str, line: int | None, problem: str) -> None:
    err = error_of(text)
    assert err.path == "run.txt"
    assert err.line == line
    assert problem in err.problem
    assert str(err).startswith(f"run.txt:{line}: " if line else "run.txt: ")


def test_line_numbers_count_comments_and_blank_lines() -> None:
    err = error_of(f"# header\n\n1 0 0 0 {IDENTITY_TUM}\n# note\n2 0 0 0 0 0 0 0\n")
    assert err.line == 5 and "zero quaternion" in err.problem


def test_euroc_seconds_are_rejected() -> None:
    err = error_of("1403636579.1,0,0,0,1,0,0,0\n1403636579.2,0,0,0,1,0,0,0\n", "euroc")
    assert err.line == 1 and "looks like seconds" in err.problem
    err = error_of("1403636579,0,0,0,1,0,0,0\n1403636580,0,0,0,1,0,0,0\n", "euroc")
    assert "look like seconds" in err.problem


@pytest.mark.parametrize("token", ["1.537165e+18", "1537165E12", "1.5371650000000000001e18"])
def test_euroc_exponent_timestamps_are_named_as_such_not_as_seconds(token: str) -> None:
    err = error_of(f"#timestamp,p,q\n1537165000000000000,0,0,0,1,0,0,0\n{token},0,0,0,1,0,0,0\n", "euroc")
    assert err.line == 3
    assert err.problem == (
        f"timestamp {token!r} is in exponent notation: integer nanoseconds must be written out in full"
    )


def test_drive_seconds_are_rejected() -> None:
    err = error_of("1403636579.10 0 0 0 1 0 0 0\n1403636579.20 0 0 0 1 0 0 0\n", "drive")
    assert "look like seconds" in err.problem and "microseconds" in err.problem


def test_euroc_column_count_error_names_the_line() -> None:
    err = error_of("#h\n1000,0,0,0,1,0,0,0\n2000000,0,0,0,1,0,0\n", "euroc")
    assert err.line == 3 and "found 7" in err.problem


def test_bytes_that_are_not_utf8_name_the_line() -> None:
    err = error_of(b"1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 \xff\n")
    assert err.line == 2 and "UTF-8" in err.problem


def test_nul_bytes_are_rejected() -> None:
    assert "binary" in error_of("1 0 0 0 0 0 0 1\x00\n").problem


def test_unknown_format_is_an_invalid_file_error() -> None:
    with pytest.raises(InvalidTrajectoryFile, match="unknown trajectory format"):
        parse_trajectory("", "bag")


def test_missing_file_names_the_path(tmp_path: Path) -> None:
    with pytest.raises(InvalidTrajectoryFile, match=r"missing\.txt: cannot read"):
        read_trajectory(tmp_path / "missing.txt")


# --- KITTI and timestamps files -------------------------------------------------------------


def test_kitti_needs_times_and_uses_them_row_by_row() -> None:
    row = "1 0 0 1.5 0 1 0 2.5 0 0 1 3.5\n"
    with pytest.raises(InvalidTrajectoryFile, match="KITTI files carry no timestamps"):
        parse_trajectory(row * 2, "kitti")
    times = np.array([10, 20, 30], dtype=np.int64)
    traj = parse_trajectory(row + row.replace("1.5", "2.5"), "kitti", times_ns=times)
    assert traj.t_ns.tolist() == [10, 20]
    np.testing.assert_allclose(traj.positions, [[1.5, 2.5, 3.5], [2.5, 2.5, 3.5]])
    np.testing.assert_allclose(traj.quat_xyzw, [[0, 0, 0, 1]] * 2)
    err = error_of(row * 4, "kitti", times_ns=times)
    assert err.line == 4 and "only 3 timestamps" in err.problem


def test_kitti_rejects_non_rotations() -> None:
    times = np.array([1, 2], dtype=np.int64)
    err = error_of("1 0 0 0 0 1 0 0 0 0 1 0\n2 0 0 0 0 1 0 0 0 0 1 0\n", "kitti", times_ns=times)
    assert err.line == 2 and "not orthonormal" in err.problem
    err = error_of("1 0 0 0 0 1 0 0 0 0 -1 0\n", "kitti", times_ns=times)
    assert err.line == 1 and "reflection" in err.problem


def test_timestamps_files_seconds_scientific_and_nanoseconds() -> None:
    assert parse_timestamps("0.000000e+00\n1.036630e-01\n2.073350e-01\n").tolist() == [
        0,
        103663000,
        207335000,
    ]
    assert parse_timestamps("1403636579763555527\n1403636579813555527\n").tolist() == [
        1403636579763555527,
        1403636579813555527,
    ]
    assert parse_timestamps("0\n1\n2\n").tolist() == [0, 1_000_000_000, 2_000_000_000]
    assert parse_timestamps("0\n100000000\n200000000\n").tolist() == [0, 100000000, 200000000]
    with pytest.raises(InvalidTrajectoryFile, match=r"times.txt:3: duplicate"):
        parse_timestamps("1.0\n2.0\n2.0\n", source="times.txt")
    with pytest.raises(InvalidTrajectoryFile, match=r"times.txt:2: expected 1 timestamp"):
        parse_timestamps("1.0\n2.0 3.0\n", source="times.txt")
    with pytest.raises(InvalidTrajectoryFile, match="empty file"):
        parse_timestamps("\n", source="times.txt")


def test_timestamps_round_trip(tmp_path: Path) -> None:
    t = np.array([1403636579763555527, 1403636579863555528], dtype=np.int64)
    (tmp_path / "s.txt").write_text(format_timestamps(t, "s"))
    (tmp_path / "ns.txt").write_text(format_timestamps(t, "ns"))
    assert read_timestamps(tmp_path / "s.txt").tolist() == t.tolist()
    assert read_timestamps(tmp_path / "ns.txt").tolist() == t.tolist()


# --- round trips and the two parsing paths ----------------------------------------------------


@pytest.mark.parametrize("fmt", ["tum", "euroc", "drive", "kitti"])
def test_write_then_read_is_exact(fmt: str, tmp_path: Path) -> None:
    traj = estimate_of(ground_truth(300, seed=5), seed=6)
    path = tmp_path / "t.txt"
    write_trajectory(path, traj, fmt)
    back = read_trajectory(path, fmt, times_ns=traj.t_ns)
    assert back.t_ns.tolist() == traj.t_ns.tolist()
    if fmt == "kitti":  # through a rotation matrix: equal to rounding
        np.testing.assert_allclose(back.positions, traj.positions, rtol=0, atol=0)
        dots = np.abs(np.einsum("ij,ij->i", back.quat_xyzw, traj.quat_xyzw))
        np.testing.assert_allclose(dots, 1.0, atol=1e-12)
    else:  # repr floats: bit-exact, and renormalising a unit quaternion changes at most an ulp
        np.testing.assert_array_equal(back.positions, traj.positions)
        np.testing.assert_allclose(back.quat_xyzw, traj.quat_xyzw, rtol=0, atol=1e-15)


@pytest.mark.parametrize("fmt", ["tum", "euroc", "drive"])
@pytest.mark.parametrize("header", ["# comment\n", "", "\n\n# a\n# b\n", "timestamp,x,y\n"])
def test_fast_and_reference_readers_agree(fmt: str, header: str) -> None:
    if header.startswith("timestamp") and fmt != "euroc":
        return  # a header without `#` is EuRoC's only
    traj = estimate_of(ground_truth(200, seed=7), seed=8)
    text = header + format_trajectory(traj, fmt).replace("\n", "  # note\n", 3)
    layout = layouts._LAYOUTS[layouts.TrajectoryFormat(fmt)]
    table = fast_reader._fast_table(text.encode(), layout)
    assert table.t_ns is not None and table.time_tokens is None  # converted on the vectorised path
    fast = fast_reader.parse_fast(text.encode(), layouts.TrajectoryFormat(fmt))
    slow = reference.parse_reference(text, layouts.TrajectoryFormat(fmt))
    assert fast is not None
    assert fast.t_ns.tolist() == slow.t_ns.tolist()
    np.testing.assert_array_equal(fast.positions, slow.positions)
    np.testing.assert_array_equal(fast.quat_xyzw, slow.quat_xyzw)


def test_first_tokens_near_the_end_of_a_short_buffer() -> None:
    # the sliding window cannot reach the last lines: they are copied one by one
    traj = parse_trajectory("1 0 0 0 0 0 0 1\n2.5 0 0 0 0 0 0 1")
    assert traj.t_ns.tolist() == [1_000_000_000, 2_500_000_000]


def test_mixed_timestamp_widths_are_grouped() -> None:
    rows = [f"{t} 0 0 0 0 0 0 1" for t in ("9.5", "10", "10.25", "100.125", "1000.000000001")]
    assert parse_trajectory("\n".join(rows)).t_ns.tolist() == [
        9_500_000_000,
        10_000_000_000,
        10_250_000_000,
        100_125_000_000,
        1_000_000_000_001,
    ]


def test_fast_path_hands_over_on_unusual_input() -> None:
    layout = layouts._LAYOUTS[layouts.TrajectoryFormat.TUM]
    unusual = (
        "1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n",
        "1,0\n",
        "1 0 0 0 0 0 0 1\r2\n",
        "1" * 40 + " 0 0 0 0 0 0 1\n",
    )
    for text in (*unusual, "1 0 0 0 0 0 0 1 # é\n"):
        with pytest.raises(fast_reader._FastPathMiss):
            fast_reader._fast_table(text.encode(), layout)
    # a NaN is read, then refused by validation: the reference reader names the line
    assert fast_reader.parse_fast(b"1 nan 0 0 0 0 0 1\n", layouts.TrajectoryFormat.TUM) is None
    assert error_of("1 nan 0 0 0 0 0 1\n").line == 1
    # leading whitespace is read by both readers alike
    fast = fast_reader.parse_fast(b" 1 0 0 0 0 0 0 1\n", layouts.TrajectoryFormat.TUM)
    assert fast is not None and fast.t_ns.tolist() == [1_000_000_000]
    assert parse_trajectory(" 1 0 0 0 0 0 0 1\n").t_ns.tolist() == [1_000_000_000]


def token_matrix(tokens: list[str]) -> np.ndarray:
    S = np.array([t.encode() for t in tokens], dtype="S")
    return S.view(np.uint8).reshape(len(tokens), S.dtype.itemsize)


def test_exact_time_ints_vectorised_equals_decimal() -> None:
    tokens = ["0", "1.5", "1403636579.763555527", "12.", "999999999.000000001", "7.1"]
    got = fast_reader._exact_time_ints(token_matrix(tokens), 9)
    assert got is not None
    assert got.tolist() == [
        0,
        1_500_000_000,
        1403636579763555527,
        12_000_000_000,
        999999999000000001,
        7_100_000_000,
    ]
    for unusual in (["-1.5"], ["1e3"], ["1.0000000001"], [".5"], ["1.2.3"]):
        assert fast_reader._exact_time_ints(token_matrix(unusual), 9) is None


def test_fast_path_declines_mixed_column_counts_that_sum_right() -> None:
    # 7 + 9 numbers = 2 * 8: the regex count catches it, and the line parser names the line.
    err = error_of(tum("1 0 0 0 0 0 1", f"2 0 0 0 {IDENTITY_TUM} 5"))
    assert err.line == 1 and "found 7" in err.problem


# --- fuzz: nothing but InvalidTrajectoryFile ----------------------------------------------------

TOKENS = st.sampled_from(
    [
        "0",
        "1",
        "-1",
        "1.5",
        "1e3",
        "nan",
        "inf",
        "x",
        "#",
        ",",
        " ",
        "\t",
        "\n",
        "\r",
        ".",
        "-",
        "1.2.3",
        "1e400",
        "0.999",
        "99999999999999999999",
        "\x00",
        "é",
    ]
)


@settings(max_examples=300, deadline=None)
@given(st.lists(TOKENS, max_size=60).map("".join), st.sampled_from(["tum", "euroc", "drive", "kitti"]))
def test_parsers_raise_only_invalid_trajectory_file_on_token_soup(text: str, fmt: str) -> None:
    times = np.arange(100, dtype=np.int64)
    with contextlib.suppress(InvalidTrajectoryFile):
        parse_trajectory(text, fmt, times_ns=times)
    with contextlib.suppress(InvalidTrajectoryFile):
        parse_timestamps(text)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200), st.sampled_from(["tum", "euroc", "drive", "kitti"]))
def test_parsers_raise_only_invalid_trajectory_file_on_bytes(data: bytes, fmt: str) -> None:
    with contextlib.suppress(InvalidTrajectoryFile):
        parse_trajectory(data, fmt, times_ns=np.arange(100, dtype=np.int64))
    with contextlib.suppress(InvalidTrajectoryFile):
        parse_timestamps(data)


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=300))
def test_parsers_raise_only_invalid_trajectory_file_on_text(text: str) -> None:
    with contextlib.suppress(InvalidTrajectoryFile):
        parse_trajectory(text)


# --- property: the vectorised path and the line parser agree on every input ---------------------

SEPARATORS = st.sampled_from([" ", "  ", "\t", " \t "])


@st.composite
def trajectory_texts(draw: st.DrawFn, fmt: str = "tum") -> str:
    """TUM-like text: random number formatting, separators, blank lines, comments, CRLF, and now
    and then a broken line (wrong column count, bad quaternion, repeated time)."""
    n = draw(st.integers(1, 12))
    t = 1_600_000_000.0
    lines = []
    if draw(st.booleans()):
        lines.append("# timestamp tx ty tz qx qy qz qw")
    for _ in range(n):
        t += draw(st.sampled_from([0.01, 0.1, 1.0, 0.0]))
        stamp = draw(st.sampled_from([f"{t:.6f}", f"{t:.9f}", f"{t:.2f}", f"{t}"]))
        if fmt == "euroc":
            stamp = str(round(t * 1e9))
        elif fmt == "drive":
            stamp = draw(st.sampled_from([f"{t * 1e6:.3f}", str(round(t * 1e6))]))
        q = draw(
            st.sampled_from(
                [(0.0, 0.0, 0.0, 1.0), (0.5, -0.5, 0.5, -0.5), (0.0, 0.0, 0.6, 0.8), (0, 0, 0, 0)]
            )
        )
        xyz = draw(st.lists(st.floats(-1e4, 1e4, allow_nan=False), min_size=3, max_size=3))
        fields = [stamp, *(draw(st.sampled_from([repr(v), f"{v:.6f}", f"{v:.3e}"])) for v in xyz)]
        fields += [repr(float(c)) for c in q]
        if draw(st.integers(0, 20)) == 0:
            fields = fields[:-1]
        sep = draw(st.sampled_from([",", ", "])) if fmt == "euroc" else draw(SEPARATORS)
        line = sep.join(fields)
        if draw(st.integers(0, 5)) == 0:
            line += "  # note"
        lines.append(line)
        if draw(st.integers(0, 6)) == 0:
            lines.append("")
    newline = draw(st.sampled_from(["\n", "\r\n"]))
    return newline.join(lines) + draw(st.sampled_from(["", newline]))


def parse_line_by_line(text: str, fmt: str = "tum") -> object:
    layout = layouts._LAYOUTS[layouts.TrajectoryFormat(fmt)]
    table = None
    try:
        table = reference._slow_table(text, layout)
        traj = validation._build(table, layout, None)
    except layouts._Problem as problem:
        return ("error", problem.problem, validation._line_of(problem, table))
    return (traj.t_ns.tolist(), traj.positions.tolist(), traj.quat_xyzw.tolist())


@settings(max_examples=200, deadline=None)
@given(
    st.sampled_from(["tum", "euroc", "drive"]).flatmap(lambda f: st.tuples(st.just(f), trajectory_texts(f)))
)
def test_fast_path_and_line_parser_agree_on_generated_files(case: tuple[str, str]) -> None:
    fmt, text = case
    try:
        traj = parse_trajectory(text, fmt, source="f")
        got: object = (traj.t_ns.tolist(), traj.positions.tolist(), traj.quat_xyzw.tolist())
    except InvalidTrajectoryFile as err:
        got = ("error", err.problem, err.line)
    assert got == parse_line_by_line(text, fmt)


def test_a_utf8_byte_order_mark_is_ignored() -> None:
    assert parse_trajectory(b"\xef\xbb\xbf1 0 0 0 0 0 0 1\n").t_ns.tolist() == [1_000_000_000]
    assert parse_trajectory("\ufeff1 0 0 0 0 0 0 1\n").t_ns.tolist() == [1_000_000_000]
    assert parse_timestamps(b"\xef\xbb\xbf0.5\n1.5\n").tolist() == [500_000_000, 1_500_000_000]


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=3, max_size=3),
            st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=3, max_size=3),
            st.sampled_from(["{!r}", "{:.6e}", "{:.9f}"]),
            SEPARATORS,
        ),
        min_size=1,
        max_size=8,
    ),
    st.booleans(),
)
def test_kitti_fast_path_and_line_parser_agree(
    rows: list[tuple[list[float], list[float], str, str]], blank: bool
) -> None:
    from scipy.spatial.transform import Rotation

    lines = []
    for rotvec, t, fmt, sep in rows:
        R = Rotation.from_rotvec(rotvec).as_matrix()
        M = np.concatenate([R, np.array(t)[:, None]], axis=1).ravel()
        lines.append(sep.join(fmt.format(float(v)) for v in M))
        if blank:
            lines.append("")
    text = "\n".join(lines)
    times = np.arange(1, 100, dtype=np.int64)
    layout = layouts._LAYOUTS[layouts.TrajectoryFormat.KITTI]
    fast = validation._build(fast_reader._fast_table(text.encode(), layout), layout, times)
    slow = validation._build(reference._slow_table(text, layout), layout, times)
    assert fast.t_ns.tolist() == slow.t_ns.tolist()
    np.testing.assert_array_equal(fast.positions, slow.positions)
    np.testing.assert_array_equal(fast.quat_xyzw, slow.quat_xyzw)


@pytest.mark.parametrize("fmt", ["tum", "kitti", "euroc", "drive"])
@pytest.mark.parametrize("text", ["", "# only a comment\n", "\n  \n", "\ufeff# after a BOM\n"])
def test_a_file_without_poses_is_an_error_unless_empty_is_allowed(fmt: str, text: str) -> None:
    with pytest.raises(InvalidTrajectoryFile, match="empty file"):
        parse_trajectory(text, fmt, source="loc.txt", times_ns=np.zeros(0, dtype=np.int64))
    empty = parse_trajectory(text, fmt, source="loc.txt", allow_empty=True)
    assert len(empty) == 0 and empty.positions.shape == (0, 3) and empty.quat_xyzw.shape == (0, 4)


def test_allow_empty_still_rejects_a_bad_line() -> None:
    with pytest.raises(InvalidTrajectoryFile, match=r"loc.txt:2: expected 8 columns, found 2"):
        parse_trajectory("# header\n1 2\n", "tum", source="loc.txt", allow_empty=True)


# --- the fast reader against the reference reader, on generated and malformed files -------------


EDITS = ["", *(token for token in TOKENS.elements if token != "\x00")]


@st.composite
def malformed(draw: st.DrawFn, fmt: str) -> str:
    """A generated file, then a few edits: a token of TOKENS inserted, a span deleted or replaced
    (no NUL byte: `parse_trajectory` refuses those before either reader runs)."""
    text = draw(trajectory_texts(fmt))
    for _ in range(draw(st.integers(0, 3))):
        at = draw(st.integers(0, len(text)))
        cut = draw(st.integers(0, 3))
        text = text[:at] + draw(st.sampled_from(EDITS)) + text[at + cut :]
    return text


def outcome(read: Callable[[], Trajectory]) -> object:
    try:
        traj = read()
    except InvalidTrajectoryFile as err:
        return ("error", err.problem, err.line)
    return (traj.t_ns.tolist(), traj.positions.tolist(), traj.quat_xyzw.tolist())


@settings(max_examples=400, deadline=None)
@given(
    st.sampled_from(["tum", "euroc", "drive"]).flatmap(lambda f: st.tuples(st.just(f), malformed(f))),
    st.sampled_from(list(DuplicateStamps)),
)
def test_fast_reader_agrees_with_the_reference_reader(
    case: tuple[str, str], duplicates: DuplicateStamps
) -> None:
    """Whenever the fast reader returns a trajectory it is exactly the reference reader's, and
    `parse_trajectory` (fast, else reference) always gives the reference reader's result or error."""
    fmt, text = case
    f = TrajectoryFormat(fmt)
    expected = outcome(lambda: reference.parse_reference(text, f, source="f", duplicates=duplicates))
    fast = fast_reader.parse_fast(text.encode("utf-8", "surrogatepass"), f, duplicates=duplicates)
    if fast is not None:
        assert (fast.t_ns.tolist(), fast.positions.tolist(), fast.quat_xyzw.tolist()) == expected
    assert outcome(lambda: parse_trajectory(text, fmt, source="f", duplicates=duplicates)) == expected


def test_the_fast_reader_reads_the_generated_files() -> None:
    """The agreement above is not vacuous: well-formed files do take the fast path."""
    traj = estimate_of(ground_truth(50, seed=3), seed=4)
    for fmt in ("tum", "euroc", "drive"):
        assert (
            fast_reader.parse_fast(format_trajectory(traj, fmt).encode(), TrajectoryFormat(fmt)) is not None
        )


@pytest.mark.parametrize("duplicates", ["keep-first", "keep-last"])
def test_repeated_stamps_are_kept_once_on_request(duplicates: str) -> None:
    text = tum(
        f"1 0 0 0 {IDENTITY_TUM}",
        f"2 1 0 0 {IDENTITY_TUM}",
        f"2 2 0 0 {IDENTITY_TUM}",
        f"3 3 0 0 {IDENTITY_TUM}",
    )
    assert "duplicate timestamp" in error_of(text).problem and error_of(text).line == 3
    traj = parse_trajectory(text, duplicates=duplicates)
    assert traj.t_ns.tolist() == [1_000_000_000, 2_000_000_000, 3_000_000_000]
    assert traj.positions[:, 0].tolist() == [0.0, 1.0 if duplicates == "keep-first" else 2.0, 3.0]
    # decreasing stamps stay an error
    err = error_of(tum(f"2 0 0 0 {IDENTITY_TUM}", f"1 0 0 0 {IDENTITY_TUM}"), duplicates=duplicates)
    assert "decreasing" in err.problem and err.line == 2
