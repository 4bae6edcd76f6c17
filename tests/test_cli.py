"""The `drivebench` command's error contract (DESIGN §9): one `error:` line, exit 2, no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["evaluate", "a.txt", "b.txt", "--align", "foo"], "argument --align: invalid choice: 'foo'"),
        (["evaluate"], "the following arguments are required: REF, EST"),
        (["nosuch"], "invalid choice: 'nosuch'"),
        (["placerec", "r.txt", "l.txt", "--mode", "loose"], "argument --mode: invalid choice"),
    ],
)
def test_a_bad_command_line_is_one_error_line_and_exit_2(
    argv: list[str], says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: drivebench") and says in lines[0]


def test_a_missing_file_is_one_error_line_naming_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "examples/groundtruth.txt", "/nonexistent/est.txt"]) == 2
    assert capsys.readouterr().err == "error: /nonexistent/est.txt: no such file\n"


def test_a_reader_closing_the_pipe_early_is_not_an_error() -> None:
    # The read end is closed before the command writes, so its first write meets EPIPE for certain
    # (`| head` would leave it to the pipe buffer's size whether the write ever fails).
    args = ["evaluate", "examples/groundtruth.txt", "examples/estimate.txt", "--json"]
    child = subprocess.Popen(
        [sys.executable, "-m", "app.cli", *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert child.stdout is not None and child.stderr is not None
    child.stdout.close()
    stderr = child.stderr.read().decode()
    assert child.wait(timeout=60) == 0, stderr
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr
