"""Rank intervals from stored session results (app.submissions.confidence): hand-computed cases,
the identity resample equal to the pooled aggregate, and no invented interval."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from app.submissions import confidence


def _ate(*rmse: float | None) -> list[dict[str, object] | None]:
    return [None if v is None else {"ate": {"trans": {"rmse": v}}} for v in rmse]


def test_mean_of_three_sessions_spans_the_extremes() -> None:
    # With 3 sessions, a replicate of one session drawn 3 times has probability 1/27 > 2.5 %, so the
    # 2000 replicates hold more than 50 copies of the smallest and of the largest mean: [1, 4].
    (interval,) = confidence.rank_intervals("ate_rmse_m", [_ate(1.0, 2.0, 4.0)])
    assert (interval.low, interval.high, interval.note) == (1.0, 4.0, None)
    assert confidence.pooled_values("ate_rmse_m", [_ate(1.0, 2.0, 4.0)]) == [7.0 / 3.0]


def test_single_session_and_no_session_have_no_interval() -> None:
    one, none = confidence.rank_intervals("ate_rmse_m", [_ate(1.0, None, None), _ate(None, None, None)])
    assert (one.low, one.high, one.note) == (None, None, confidence.NOTE_ONE_SESSION)
    assert (none.low, none.high, none.note) == (None, None, confidence.NOTE_NO_SESSION)


def test_a_metric_undefined_in_some_replicates_has_no_interval() -> None:
    # Two of three sessions failed: a replicate drawing only them (p = 8/27) has no ATE at all.
    (interval,) = confidence.rank_intervals("ate_rmse_m", [_ate(1.0, 2.0, None) + _ate(None, None)])
    assert interval.note == confidence.NOTE_UNDEFINED and interval.low is None


def test_ratio_of_sums_pools_counts_and_lengths() -> None:
    pairs = [
        {"n_tp": 10.0, "length_m": 100.0, "duration_s": 50.0},
        {"n_tp": 30.0, "length_m": 100.0, "duration_s": 150.0},
    ]
    assert confidence.pooled_values("n_tp_per_m", [pairs]) == [0.2]
    assert confidence.pooled_values("n_tp_per_s", [pairs]) == [0.2]
    (per_m,) = confidence.rank_intervals("n_tp_per_m", [pairs])
    assert (per_m.low, per_m.high) == (0.1, 0.3)


def test_every_entry_uses_the_same_draws() -> None:
    # Entry 2 is entry 1 shifted by 10: with common draws its interval is shifted by exactly 10.
    a, b = confidence.rank_intervals("ate_rmse_m", [_ate(1.0, 2.5, 4.0, 0.5), _ate(11.0, 12.5, 14.0, 10.5)])
    assert a.low is not None and b.low is not None and a.high is not None and b.high is not None
    assert abs((b.low - a.low) - 10.0) < 1e-12 and abs((b.high - a.high) - 10.0) < 1e-12


def test_a_five_session_interval_has_its_published_value() -> None:
    # Pinned: the mean of (0.3, 0.9, 0.4, 1.7, 0.2) over the 2000 fixed draws.
    (interval,) = confidence.rank_intervals("ate_rmse_m", [_ate(0.3, 0.9, 0.4, 1.7, 0.2)])
    assert interval.low == pytest.approx(0.28, abs=1e-12) and interval.high == pytest.approx(1.24, abs=1e-12)


def test_the_interval_is_the_same_in_another_process() -> None:
    entries = [_ate(0.3, 0.9, 0.4, 1.7, 0.2)]
    code = (
        "import json; from app.submissions.confidence import rank_intervals; "
        f"i = rank_intervals('ate_rmse_m', {entries!r})[0]; print(json.dumps([i.low, i.high]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    (here,) = confidence.rank_intervals("ate_rmse_m", entries)
    assert json.loads(out) == [here.low, here.high]
