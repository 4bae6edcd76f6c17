"""`export-public`: the participants' copy holds no test-split ground truth value anywhere."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from app.benchmarks.errors import BenchmarkError, HiddenGroundTruth
from app.benchmarks.export import export_public
from app.benchmarks.folder import BenchmarkFolder, read_benchmark
from app.benchmarks.spec import Split
from app.cli import main

NUMBER = re.compile(rb"-?\d+\.\d+(?:e-?\d+)?")


def _numbers(path: Path) -> set[bytes]:
    return set(NUMBER.findall(path.read_bytes()))


def _pose_values(path: Path) -> set[bytes]:
    """The x y z qx qy qz qw tokens of a TUM file (not the timestamps, which are image times)."""
    values: set[bytes] = set()
    for line in path.read_bytes().splitlines():
        values.update(line.split()[1:])
    return values


@pytest.fixture(scope="module")
def public(demo: BenchmarkFolder, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("public") / "copy"
    report = export_public(demo.root, out)
    assert report.sessions == 15 and report.groundtruth_sessions == 6
    return out


def test_no_test_ground_truth_value_appears_anywhere_in_the_copy(demo: BenchmarkFolder, public: Path) -> None:
    hidden: set[bytes] = set()
    shown: set[bytes] = set()
    for session in demo.spec.sessions:
        values = _pose_values(demo.files(session.name).groundtruth)  # type: ignore[arg-type]
        (hidden if session.split is Split.TEST else shown).update(v for v in values if len(v) >= 8)
    assert len(hidden) > 100_000  # the check covers every pose value of the 9 test sessions
    exported: set[bytes] = set()
    for path in public.rglob("*"):
        if path.is_file():
            exported |= _numbers(path)
    assert hidden & exported == set()
    # Control: the same search finds the train ground truth, which is public.
    assert len(shown & exported) > 0.99 * len(shown)


def test_copy_has_the_public_files_and_no_baselines(demo: BenchmarkFolder, public: Path) -> None:
    copy = read_benchmark(public)
    assert copy.spec.public_copy
    assert not (public / "baselines").exists()
    for session in demo.spec.sessions:
        assert (
            copy.files(session.name).odometry.read_bytes() == demo.files(session.name).odometry.read_bytes()
        )
        assert copy.image_timestamps(session.name).tolist() == demo.image_timestamps(session.name).tolist()
        assert copy.has_groundtruth(session.name) is (session.split is Split.TRAIN)
    test_session = next(s.name for s in demo.spec.sessions if s.split is Split.TEST)
    with pytest.raises(HiddenGroundTruth, match="hidden in this copy"):
        copy.groundtruth(test_session)
    # Apart from the public_copy flag, the definition is the benchmark's.
    assert copy.spec.model_copy(update={"public_copy": False}) == demo.spec


def test_a_public_copy_holding_test_ground_truth_is_refused(
    demo: BenchmarkFolder, public: Path, tmp_path: Path
) -> None:
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(public, broken)
    test_session = next(s.name for s in demo.spec.sessions if s.split is Split.TEST)
    source = demo.files(test_session).groundtruth
    assert source is not None
    location, stamp = test_session.split("/")
    shutil.copyfile(source, broken / "sessions" / location / stamp / "groundtruth.txt")
    with pytest.raises(BenchmarkError, match="must not hold test-split ground truth"):
        read_benchmark(broken)


def test_cli_export_public(demo: BenchmarkFolder, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "copy"
    assert main(["dataset", "export-public", str(demo.root), str(out)]) == 0
    assert capsys.readouterr().out == (
        f"wrote {out}: 15 sessions, ground truth of 6 train sessions (test ground truth withheld)\n"
    )
    assert main(["dataset", "export-public", str(demo.root), str(out)]) == 2
    assert "output folder is not empty" in capsys.readouterr().err
