"""The rank-confidence bootstrap (app.scoring.bootstrap): pooled replicates and percentile
intervals against hand-computed values, and fixed, reproducible draws."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from app.scoring import bootstrap as bs

# Three hand-picked replicates of two sessions: {0, 0}, {0, 1}, {1, 1}.
INDICES = np.array([[0, 0], [0, 1], [1, 1]], dtype=np.intp)
COUNTS = bs.draw_counts(INDICES, 2)


def test_draw_counts_count_each_session_per_replicate() -> None:
    assert COUNTS.tolist() == [[2.0, 0.0], [1.0, 1.0], [0.0, 2.0]]


def test_pooled_replicates_equal_hand_computed_values() -> None:
    values = np.array([[1.0, 3.0]])
    weights = np.array([[1.0, 3.0]])
    assert bs.pooled_mean(COUNTS, values).tolist() == [[1.0, 2.0, 3.0]]
    assert bs.pooled_median(COUNTS, values).tolist() == [[1.0, 2.0, 3.0]]
    # Σ w v / Σ w: {0,1} → (1·1 + 3·3) / 4 = 2.5
    assert bs.pooled_weighted_mean(COUNTS, values, weights).tolist() == [[1.0, 2.5, 3.0]]
    # sqrt(Σ w v² / Σ w): {0,1} → sqrt((1 + 27) / 4) = sqrt(7)
    assert bs.pooled_rms(COUNTS, values, weights) == pytest.approx(np.array([[1.0, 7**0.5, 3.0]]), rel=1e-15)
    # Σ v / Σ w: {0,1} → 4 / 4 = 1
    assert bs.pooled_ratio_of_sums(COUNTS, values, weights).tolist() == [[1.0, 1.0, 1.0]]


def test_a_session_without_a_value_is_left_out_and_an_all_missing_replicate_is_undefined() -> None:
    values = np.array([[2.0, np.nan]])
    mean = bs.pooled_mean(COUNTS, values)
    assert mean[0, :2].tolist() == [2.0, 2.0] and np.isnan(mean[0, 2])
    median = bs.pooled_median(COUNTS, values)
    assert median[0, :2].tolist() == [2.0, 2.0] and np.isnan(median[0, 2])
    low, high = bs.percentile_interval(mean)
    assert np.isnan(low[0]) and np.isnan(high[0])


def test_the_median_from_draw_counts_equals_numpy_median_of_the_drawn_values() -> None:
    rng = np.random.default_rng(3)
    values = rng.uniform(0.0, 5.0, size=(4, 7))
    values[1, 2] = np.nan  # a session without a value
    values[2, 4] = values[2, 5]  # equal values
    indices = bs.resample_indices(7, replicates=300)
    got = bs.pooled_median(bs.draw_counts(indices, 7), values)
    drawn = values[:, indices]  # (E, B, n)
    expected = np.array([[np.median(row[np.isfinite(row)]) for row in entry] for entry in drawn])
    assert np.array_equal(got, expected)


def test_percentile_interval_interpolates_linearly_between_order_statistics() -> None:
    # 2.5th percentile of (1, 2, 3): position 0.025·2 = 0.05 → 1.05; 97.5th: 1.95 → 2.95.
    low, high = bs.percentile_interval(np.array([[3.0, 1.0, 2.0]]))
    assert low[0] == pytest.approx(1.05, abs=1e-15) and high[0] == pytest.approx(2.95, abs=1e-15)


def test_draws_are_fixed_by_the_seed_and_within_range() -> None:
    a = bs.resample_indices(5)
    assert a.shape == (bs.BOOTSTRAP_REPLICATES, 5) and a.min() == 0 and a.max() == 4
    assert np.array_equal(a, bs.resample_indices(5))
    assert not np.array_equal(a, bs.resample_indices(5, seed=bs.BOOTSTRAP_SEED + 1))
    with pytest.raises(ValueError, match="cannot resample 0 sessions"):
        bs.resample_indices(0)


def test_the_published_draws_are_pinned() -> None:
    # The intervals on the pages come from these draws. numpy does not promise the same stream of
    # `Generator.integers` across releases: if an upgrade changes it, this fails, and the boards must
    # be rebuilt (and the change announced) rather than drift silently.
    assert bs.resample_indices(5)[:3].tolist() == [[4, 3, 3, 2, 0], [1, 0, 4, 3, 1], [1, 2, 0, 2, 2]]


def test_draws_are_the_same_in_another_process() -> None:
    code = (
        "import json; from app.scoring.bootstrap import resample_indices; "
        "print(json.dumps(resample_indices(7)[:50].tolist()))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == bs.resample_indices(7)[:50].tolist()


def test_overlap_is_closed_and_false_without_both_intervals() -> None:
    assert bs.intervals_overlap(1.0, 2.0, 2.0, 3.0)
    assert not bs.intervals_overlap(1.0, 2.0, 2.5, 3.0)
    assert bs.intervals_overlap(1.0, 5.0, 2.0, 3.0)
    assert not bs.intervals_overlap(None, None, 1.0, 2.0)
