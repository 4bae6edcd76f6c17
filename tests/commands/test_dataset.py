"""`drivebench dataset generate` through the real CLI entry point."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.benchmarks.folder import read_benchmark
from app.cli import main


def test_generate_writes_a_readable_benchmark_and_reports_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bench"
    assert main(["dataset", "generate", str(out), "--preset", "demo", "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"wrote {out}: 15 sessions, ")
    assert "7 baseline archives" in printed
    bench = read_benchmark(out)
    assert bench.spec.source is not None and bench.spec.source.seed == 3
    assert (out / "baselines" / "odometry" / "wheel-odometry.zip").is_file()
    assert (out / "baselines" / "place-recognition" / "place-recognizer.json").is_file()


def test_generate_into_a_non_empty_folder_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "keep.txt").write_text("x")
    assert main(["dataset", "generate", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {tmp_path}: output folder is not empty (choose a new folder)\n"


@pytest.mark.parametrize("argv", [["--preset", "kitti"], ["--seed", "-1"], ["--seed", "x"]])
def test_generate_rejects_bad_arguments(tmp_path: Path, argv: list[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["dataset", "generate", str(tmp_path / "b"), *argv])
    assert info.value.code == 2


def test_dataset_needs_a_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["dataset"])
    assert info.value.code == 2
    assert "the following arguments are required: SUBCOMMAND" in capsys.readouterr().err
