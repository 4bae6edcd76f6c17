"""The one JSON-safe conversion of results (CLI `--json` and the worker's stored results)."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from app.scoring.evaluation import evaluate_trajectory, pool_evaluations
from app.scoring.json_safe import json_safe
from app.scoring.options import EvaluationOptions
from tests.scoring.trajgen import estimate_of, ground_truth


def cli_json_safe_before(value: Any) -> Any:
    """The CLI's conversion before it was shared (app/commands/evaluate.py), kept verbatim as the
    reference: the shared one must print exactly what it printed wherever it printed anything."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: cli_json_safe_before(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [cli_json_safe_before(v) for v in value]
    return value


def cli_text(obj: Any, convert: Any) -> str:
    return json.dumps(convert(obj), indent=2, allow_nan=False)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float64("nan"), np.float32("inf")])
def test_non_finite_floats_and_numpy_floats_become_null(bad: float) -> None:
    assert json_safe(bad) is None
    assert json_safe({"a": [1.0, bad, (bad, 2)]}) == {"a": [1.0, None, [None, 2]]}


def test_numpy_scalars_become_python_scalars_of_the_same_value() -> None:
    out = json_safe([np.int64(7), np.int32(-3), np.float32(0.5), np.float64(2.25), np.bool_(True)])
    assert out == [7, -3, 0.5, 2.25, True]
    assert [type(v) for v in out] == [int, int, float, float, bool]
    assert json.dumps(out, allow_nan=False) == "[7, -3, 0.5, 2.25, true]"


def test_arrays_become_nested_lists_with_null_for_non_finite_entries() -> None:
    assert json_safe(np.arange(6, dtype=np.int64).reshape(2, 3)) == [[0, 1, 2], [3, 4, 5]]
    assert json_safe(np.array([1.5, np.nan, -np.inf])) == [1.5, None, None]
    assert json_safe(np.array([True, False])) == [True, False]
    assert json_safe(np.zeros((0, 3))) == []


def test_keys_are_spelled_as_json_dumps_spells_them() -> None:
    keyed = {"s": 1, 2: 2, 0.5: 3, True: 4, None: 5, np.int64(9): 6}
    assert json_safe(keyed) == {"s": 1, "2": 2, "0.5": 3, "true": 4, "null": 5, "9": 6}
    plain = {"s": 1, 2: 2, 0.5: 3, True: 4, None: 5}
    assert json.dumps(json_safe(plain)) == json.dumps(plain)


def test_the_cli_json_of_an_evaluation_is_unchanged_byte_for_byte() -> None:
    gt = ground_truth(600, seed=3)
    evaluation = evaluate_trajectory(gt, estimate_of(gt, seed=4))
    d = evaluation.to_dict()
    assert cli_text(d, json_safe) == cli_text(d, cli_json_safe_before)
    pooled = pool_evaluations([evaluation, evaluate_trajectory(gt, estimate_of(gt, seed=5))])
    assert cli_text(pooled, json_safe) == cli_text(pooled, cli_json_safe_before)


def test_undefined_quantities_print_null_as_before() -> None:
    # A 30 m path has no 50/100/200 m drift segment: those entries are NaN and print as null.
    gt = ground_truth(300, seed=6, rate_hz=10.0)
    d = evaluate_trajectory(gt, estimate_of(gt, seed=7), EvaluationOptions()).to_dict()
    text = cli_text(d, json_safe)
    assert text == cli_text(d, cli_json_safe_before)
    assert "null" in text
    assert "NaN" not in text and "Infinity" not in text


def test_results_with_numpy_values_that_the_old_cli_could_not_print_now_print() -> None:
    results = {"n": np.int64(4), "values": np.array([1.0, np.nan]), "ok": np.bool_(False)}
    with pytest.raises(TypeError):
        cli_text(results, cli_json_safe_before)
    assert json.loads(cli_text(results, json_safe)) == {"n": 4, "values": [1.0, None], "ok": False}
