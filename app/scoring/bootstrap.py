"""Rank confidence: a percentile bootstrap over sessions of a pooled metric (DESIGN §7).

An entry's aggregate pools its sessions (a mean of session values, a ratio of sums, an RMSE over
all items, ...). A bootstrap replicate draws the n sessions of the track with replacement and
pools the drawn ones exactly as scoring pools them; the 95 % interval is the 2.5th and 97.5th
percentile (numpy's default "linear" method) of the B replicates.

Replicates are fixed: `resample_indices(n)` draws them from a PCG64 generator seeded with
`BOOTSTRAP_SEED`, so every entry of a track (same n) uses the same draws (common random numbers)
and a page shows the same interval in every process, every time.

Arrays: E entries, n sessions, B replicates. Session statistics are (E, n) float64 with NaN where a
session has no value (it failed, or the metric is undefined there); `counts` (B, n) says how many
times each session was drawn. Pure numpy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from app.scoring.types import FloatArray

BOOTSTRAP_REPLICATES = 2000
BOOTSTRAP_SEED = 20181012  # the date of the first DRIVE test session; any fixed number would do
CONFIDENCE = 0.95
PERCENTILES = (100.0 * (1.0 - CONFIDENCE) / 2.0, 100.0 * (1.0 + CONFIDENCE) / 2.0)

IndexMatrix = NDArray[np.intp]
"""(B, n) session indices of each replicate."""


def resample_indices(
    n: int, replicates: int = BOOTSTRAP_REPLICATES, seed: int = BOOTSTRAP_SEED
) -> IndexMatrix:
    """(B, n) indices in [0, n): replicate b draws sessions `indices[b]` (with replacement)."""
    if n < 1 or replicates < 1:
        raise ValueError(f"cannot resample {n} sessions {replicates} times")
    rng = np.random.Generator(np.random.PCG64(seed))
    indices: IndexMatrix = rng.integers(0, n, size=(replicates, n)).astype(np.intp)
    indices.setflags(write=False)
    return indices


def draw_counts(indices: IndexMatrix, n: int) -> FloatArray:
    """(B, n) float64: how many times replicate b drew session j."""
    b = indices.shape[0]
    flat = (indices + n * np.arange(b, dtype=np.intp)[:, None]).ravel()
    return np.bincount(flat, minlength=b * n).reshape(b, n).astype(np.float64)


def _defined(values: FloatArray) -> FloatArray:
    return np.isfinite(values).astype(np.float64)


def _ratio(numerator: FloatArray, denominator: FloatArray) -> FloatArray:
    """numerator / denominator where the denominator is positive, else NaN (undefined)."""
    out = np.full(numerator.shape, np.nan)
    np.divide(numerator, denominator, out=out, where=denominator > 0)
    return out


def _zero_nan(values: FloatArray) -> FloatArray:
    return np.where(np.isfinite(values), values, 0.0)


def pooled_mean(counts: FloatArray, values: FloatArray) -> FloatArray:
    """(E, B): mean of the drawn sessions' values (sessions without a value left out)."""
    has = _defined(values)
    return _ratio(_zero_nan(values) @ counts.T, has @ counts.T)


def pooled_weighted_mean(counts: FloatArray, values: FloatArray, weights: FloatArray) -> FloatArray:
    """(E, B): Σ w·v / Σ w over the drawn sessions (the mean over all their pooled items)."""
    w = np.where(np.isfinite(values), _zero_nan(weights), 0.0)
    return _ratio((w * _zero_nan(values)) @ counts.T, w @ counts.T)


def pooled_rms(counts: FloatArray, values: FloatArray, weights: FloatArray) -> FloatArray:
    """(E, B): sqrt(Σ w·v² / Σ w): the RMSE over all items of the drawn sessions, from each
    session's RMSE `v` over its `w` items."""
    w = np.where(np.isfinite(values), _zero_nan(weights), 0.0)
    v = _zero_nan(values)
    return np.sqrt(_ratio((w * v * v) @ counts.T, w @ counts.T))


def pooled_ratio_of_sums(counts: FloatArray, numerators: FloatArray, denominators: FloatArray) -> FloatArray:
    """(E, B): Σ v / Σ w over the drawn sessions (undefined when Σ w is not positive)."""
    keep = np.isfinite(numerators) & np.isfinite(denominators)
    num = np.where(keep, numerators, 0.0)
    den = np.where(keep, denominators, 0.0)
    return _ratio(num @ counts.T, den @ counts.T)


def pooled_median(counts: FloatArray, values: FloatArray) -> FloatArray:
    """(E, B): the median of the drawn sessions' values (sessions without a value left out).

    From the draw counts rather than the drawn values: with each entry's values sorted, the
    cumulative counts of a replicate say which sorted value holds its middle item(s); an even
    number of drawn items averages the two middle ones, as `np.median` does."""
    order = np.argsort(np.where(np.isfinite(values), values, np.inf), axis=1, kind="stable")  # (E, n)
    ordered = np.take_along_axis(values, order, axis=1)  # (E, n), missing values last
    has = np.isfinite(ordered)
    drawn = counts[:, order].transpose(1, 0, 2) * has[:, None, :]  # (E, B, n) counts in value order
    cumulative = np.cumsum(drawn, axis=2)
    total = cumulative[:, :, -1]  # (E, B)
    low_k = np.floor((total - 1.0) / 2.0)
    high_k = np.floor(total / 2.0)
    # The first sorted position whose cumulative count passes k holds the k-th item (0-based).
    low_i = np.minimum((cumulative <= low_k[:, :, None]).sum(axis=2), values.shape[1] - 1)
    high_i = np.minimum((cumulative <= high_k[:, :, None]).sum(axis=2), values.shape[1] - 1)
    filled = np.where(has, ordered, 0.0)
    low_v = np.take_along_axis(filled, low_i, axis=1)
    high_v = np.take_along_axis(filled, high_i, axis=1)
    out: FloatArray = np.where(total > 0, (low_v + high_v) / 2.0, np.nan)
    return out


def percentile_interval(replicates: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(E,), (E,): the 2.5th and 97.5th percentiles of each row of (E, B) replicates; NaN for a
    row where the statistic is undefined in some replicate (no interval is invented)."""
    low, high = np.percentile(replicates, PERCENTILES, axis=1)
    bad = ~np.all(np.isfinite(replicates), axis=1)
    return np.where(bad, np.nan, low), np.where(bad, np.nan, high)


def intervals_overlap(
    low_a: float | None, high_a: float | None, low_b: float | None, high_b: float | None
) -> bool:
    """Whether the closed intervals [low_a, high_a] and [low_b, high_b] share a point (False when
    either is missing)."""
    if low_a is None or high_a is None or low_b is None or high_b is None:
        return False
    return low_a <= high_b and low_b <= high_a


__all__ = [
    "BOOTSTRAP_REPLICATES",
    "BOOTSTRAP_SEED",
    "CONFIDENCE",
    "PERCENTILES",
    "draw_counts",
    "intervals_overlap",
    "percentile_interval",
    "pooled_mean",
    "pooled_median",
    "pooled_ratio_of_sums",
    "pooled_rms",
    "pooled_weighted_mean",
    "resample_indices",
]
