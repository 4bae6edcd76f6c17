"""The shipped example files (the README's first command) are what examples/make_examples.py
writes, and `drivebench evaluate` scores them."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.scoring.formats import read_trajectory

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load_generator() -> object:
    spec = importlib.util.spec_from_file_location("make_examples", EXAMPLES / "make_examples.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_shipped_examples_are_reproduced_by_the_generator() -> None:
    # Equal to rounding: libm / SIMD cos and sin may differ in the last bit between CPUs.
    gt, est = load_generator().make()  # type: ignore[attr-defined]
    for name, generated in (("groundtruth.txt", gt), ("estimate.txt", est)):
        shipped = read_trajectory(EXAMPLES / name)
        assert shipped.t_ns.tolist() == generated.t_ns.tolist()
        np.testing.assert_allclose(shipped.positions, generated.positions, rtol=0, atol=1e-12)
        np.testing.assert_allclose(shipped.quat_xyzw, generated.quat_xyzw, rtol=0, atol=1e-12)


def test_readme_first_command_scores_the_examples(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["evaluate", str(EXAMPLES / "groundtruth.txt"), str(EXAMPLES / "estimate.txt"), "--json"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert result["matched"] == 1091 and result["coverage"] == pytest.approx(1091 / 1103)
    assert result["alignment"]["method"] == "posyaw"
    # 1 % scale error and a slow heading drift: about 1 % over 10 m segments, less over longer ones
    per_length = {entry["length_m"]: entry for entry in result["drift"]["per_length"]}
    assert 0.5 < per_length[10.0]["t_err_pct"] < 1.5
    assert per_length[200.0]["segments"] == 0  # the run is 107 m long
    assert result["length"]["ref_m"] == pytest.approx(107.2, abs=0.05)
