"""Hypothesis against every parser of untrusted input: it may refuse, with its own error naming the
file (and line or field), but never crash with anything else.

- trajectory formats (`parse_trajectory`, `parse_timestamps`, `format_trajectory`): valid files
  round-trip exactly; files with one line damaged fail naming that line;
- archive member names and whole archives (`check_member_name`, `filename_to_session`,
  `read_zip` / `check_upload` on damaged zips): only `InvalidArchive` (or `ValueError` for names);
- benchmark.yaml (`parse_yaml_model` with `BenchmarkSpec`, `CalibrationSpec`): a valid spec with one
  field replaced by an arbitrary YAML value fails only with `InvalidBenchmarkFile` naming the file.
"""

from __future__ import annotations

import contextlib
import copy
import io
import re
import zipfile
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from app.benchmarks.errors import InvalidBenchmarkFile
from app.benchmarks.naming import filename_to_session, session_to_filename
from app.benchmarks.spec import BenchmarkSpec, CalibrationSpec, parse_yaml_model
from app.scoring.errors import InvalidTrajectoryFile
from app.scoring.formats import format_trajectory, parse_timestamps, parse_trajectory
from app.scoring.trajectory import Trajectory
from app.submissions.archive import ArchiveLimits, check_member_name, check_upload, read_zip
from app.submissions.exceptions import InvalidArchive
from tests.benchmarks.test_spec import minimal_spec
from tests.service_helpers import calibration

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FORMATS = ("tum", "euroc", "drive")

# ---- trajectory formats --------------------------------------------------------------------------


@st.composite
def trajectories(draw: st.DrawFn) -> Trajectory:
    n = draw(st.integers(1, 30))
    # Whole microseconds (DRIVE files are in µs) and steps of 1 ms to 10 s: the formats tell seconds
    # from nanoseconds by the step size, so sub-millisecond steps are refused by design.
    start = draw(st.integers(0, 2 * 10**12)) * 1000
    steps = draw(st.lists(st.integers(1_000, 10**7), min_size=n, max_size=n))
    t_ns = start + 1000 * np.cumsum(np.asarray(steps, dtype=np.int64))
    finite = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)
    positions = np.asarray(draw(st.lists(st.tuples(finite, finite, finite), min_size=n, max_size=n)))
    quats = np.asarray(
        draw(
            st.lists(
                st.tuples(*(st.floats(-1, 1, allow_nan=False) for _ in range(4))).filter(
                    lambda q: sum(c * c for c in q) > 0.25
                ),
                min_size=n,
                max_size=n,
            )
        )
    )
    quats = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    return Trajectory(t_ns.astype(np.int64), positions.astype(np.float64), quats)


@FUZZ
@given(trajectories(), st.sampled_from(FORMATS))
def test_a_written_trajectory_parses_back_to_the_same_times_and_poses(traj: Trajectory, fmt: str) -> None:
    again = parse_trajectory(format_trajectory(traj, fmt), fmt, source="est.txt")
    assert np.array_equal(again.t_ns, traj.t_ns)
    assert np.allclose(again.positions, traj.positions, rtol=1e-12, atol=1e-9)
    same = np.abs(np.sum(again.quat_xyzw * traj.quat_xyzw, axis=1))  # q and -q are one rotation
    assert np.allclose(same, 1.0, atol=1e-9)


DAMAGE = st.sampled_from(["x", "nan", "inf", "1e400", "", "1 2", "#", "\x00", "é", "--1", "0x10", "1_0"])


@FUZZ
@given(trajectories().filter(lambda t: len(t) >= 2), st.sampled_from(FORMATS), st.data())
def test_a_damaged_line_is_refused_naming_the_file_and_a_line(traj: Trajectory, fmt: str, data: Any) -> None:
    lines = format_trajectory(traj, fmt).splitlines()
    data_lines = [i for i, line in enumerate(lines) if line and not line.startswith("#")]
    index = data.draw(st.sampled_from(data_lines))
    tokens = lines[index].replace(",", " ").split()
    column = data.draw(st.integers(0, len(tokens) - 1))
    tokens[column] = data.draw(DAMAGE)
    separator = "," if fmt == "euroc" else " "
    lines[index] = separator.join(tokens)
    try:
        parse_trajectory("\n".join(lines) + "\n", fmt, source="est.txt")
    except InvalidTrajectoryFile as refused:
        message = str(refused)
        assert message.startswith("est.txt"), message
        match = re.match(r"est\.txt:(\d+):", message)
        if match is not None:
            assert 1 <= int(match.group(1)) <= len(lines), message
    # Some damage is still a valid file ("" drops a column of a line only when it stays parseable):
    # then it parsed without any other exception, which is the property.


@FUZZ
@given(st.lists(st.integers(-(10**15), 10**15), min_size=1, max_size=40), st.booleans())
def test_timestamp_files_give_increasing_ns_or_a_named_refusal(values: list[int], as_seconds: bool) -> None:
    text = "\n".join(f"{v / 1e3:.6f}" if as_seconds else str(v) for v in values)
    try:
        t_ns = parse_timestamps(text, source="times.txt")
    except InvalidTrajectoryFile as refused:
        assert str(refused).startswith("times.txt")
        return
    assert t_ns.dtype == np.int64 and bool(np.all(np.diff(t_ns) > 0))


# ---- archive member names and archives -----------------------------------------------------------

LIMITS = ArchiveLimits(
    max_files=20, max_uncompressed_bytes=1 << 20, max_compression_ratio=200.0, max_member_bytes=1 << 19
)
SESSION = "B2_F1/2018-10-12_07-05-30"


@FUZZ
@given(st.text(max_size=80))
def test_member_names_are_accepted_only_when_relative_printable_and_without_dot_dot(name: str) -> None:
    try:
        check_member_name(name)
    except InvalidArchive as refused:
        assert repr(name) in str(refused)
        return
    assert not re.search(r"[\x00-\x1f\x7f-\x9f]", name)
    assert "\\" not in name and not name.startswith("/") and ".." not in name.split("/")
    with contextlib.suppress(ValueError):
        session = filename_to_session(name)
        assert session_to_filename(session) == name.rsplit("/", 1)[-1]


@pytest.mark.filterwarnings("ignore:Duplicate name")  # zipfile warns when writing them; we refuse them
@FUZZ
@given(st.lists(st.text(min_size=1, max_size=40), min_size=1, max_size=6))
def test_archives_with_arbitrary_member_names_are_read_or_refused_as_invalid(names: list[str]) -> None:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name in names:
            with contextlib.suppress(ValueError, IndexError):  # zipfile cannot write some names
                archive.writestr(name, b"1 0 0 0 0 0 0 1\n")
    with contextlib.suppress(InvalidArchive):
        members = read_zip(buffer.getvalue(), LIMITS)
        assert all(content == b"1 0 0 0 0 0 0 1\n" for content in members.values())


def _good_zip() -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(session_to_filename(SESSION), b"1 0 0 0 0 0 0 1\n" * 50)
    return buffer.getvalue()


GOOD_ZIP = _good_zip()


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(st.integers(0, len(GOOD_ZIP) - 1), st.integers(0, 255)), min_size=1, max_size=8))
def test_a_zip_with_damaged_bytes_is_accepted_or_refused_as_invalid_never_a_crash(
    patches: list[tuple[int, int]],
) -> None:
    data = bytearray(GOOD_ZIP)
    for at, value in patches:
        data[at] = value
    with contextlib.suppress(InvalidArchive):
        manifest = check_upload(io.BytesIO(bytes(data)), "r.zip", [SESSION], LIMITS)
        assert [m.session for m in manifest] == [SESSION]


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=400))
def test_arbitrary_bytes_are_accepted_as_one_file_or_refused_as_invalid(data: bytes) -> None:
    with contextlib.suppress(InvalidArchive):
        check_upload(io.BytesIO(b"PK\x03\x04" + data), "r.zip", [SESSION], LIMITS)
    with contextlib.suppress(InvalidArchive):
        check_upload(io.BytesIO(data), "r.zip", [SESSION, "B2_F1/2018-11-22_17-29-21"], LIMITS)


# ---- benchmark.yaml and calibration.yaml ---------------------------------------------------------

YAML_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=10,
)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            out += _paths(value, (*prefix, index))
    return out


def _replaced(spec: Any, path: tuple[Any, ...], value: Any) -> Any:
    changed = copy.deepcopy(spec)
    node = changed
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return changed


def _parses_or_names_the_file(text: str, model: Any, source: str) -> None:
    try:
        parse_yaml_model(text, model, source=source)
    except InvalidBenchmarkFile as refused:
        assert str(refused).startswith(f"{source}: "), str(refused)


SPEC = minimal_spec()
CALIBRATION = calibration()


@FUZZ
@given(st.sampled_from(_paths(SPEC)), YAML_VALUES)
def test_a_benchmark_yaml_with_any_field_replaced_is_read_or_refused_naming_the_file(
    path: tuple[Any, ...], value: Any
) -> None:
    try:
        text = yaml.safe_dump(_replaced(SPEC, path, value))
    except yaml.YAMLError:
        assume(False)
    _parses_or_names_the_file(text, BenchmarkSpec, "bench/benchmark.yaml")


@FUZZ
@given(st.sampled_from(_paths(CALIBRATION)), YAML_VALUES)
def test_a_calibration_yaml_with_any_field_replaced_is_read_or_refused_naming_the_file(
    path: tuple[Any, ...], value: Any
) -> None:
    text = yaml.safe_dump(_replaced(CALIBRATION, path, value))
    _parses_or_names_the_file(text, CalibrationSpec, "calibration.yaml")


@FUZZ
@given(st.text(max_size=300))
def test_arbitrary_text_as_benchmark_yaml_is_refused_naming_the_file(text: str) -> None:
    _parses_or_names_the_file(text, BenchmarkSpec, "benchmark.yaml")
