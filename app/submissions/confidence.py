"""Rank confidence of a track's entries: the 95 % bootstrap interval of the ranking metric over the
entry's sessions (DESIGN §7; the numbers: `app.scoring.bootstrap`; how each metric pools its
sessions: `Metric.pooling` in `app.benchmarks.metrics`).

Each replicate resamples the track's n sessions with replacement (the same draws for every entry of
the track: common random numbers) and pools the drawn sessions' stored results exactly as scoring
pools them into the aggregate; a session that the entry failed (or where the metric is undefined,
like s_PRF without true positives) contributes nothing, as it contributes nothing to the aggregate.
`pooled_values` is the same computation with every session drawn once: it equals the stored
aggregate (a test holds it to 1e-12).

An entry gets no interval, with the reason in `note`, when fewer than two sessions contribute a
value (a single-session entry: resampling one number says nothing) or when the metric is undefined
in some replicate (e.g. every drawn session failed). Computed when the read-model rows are written
(`app.submissions.standings`), never at read time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from app.benchmarks.metrics import METRICS, Pooling, SessionPooling, session_number
from app.scoring import bootstrap
from app.scoring.types import FloatArray

# Entries per vectorised block: bounds the (E, B, n) median array to a few tens of MB.
_BLOCK_ELEMENTS = 4_000_000

NOTE_ONE_SESSION = "one session: no interval"
NOTE_NO_SESSION = "no scored session: no interval"
NOTE_UNDEFINED = "undefined in some resamples of the sessions: no interval"

SessionMetrics = Mapping[str, Any] | None
"""One session's stored result (`SessionResult.metrics`), or None when it failed or is missing."""


@dataclass(frozen=True)
class RankInterval:
    """The 95 % percentile-bootstrap interval of an entry's ranking metric, or why there is none."""

    low: float | None
    high: float | None
    note: str | None = None


@lru_cache(maxsize=16)
def _draws(n: int) -> tuple[bootstrap.IndexMatrix, FloatArray]:
    indices = bootstrap.resample_indices(n)
    counts = bootstrap.draw_counts(indices, n)
    counts.setflags(write=False)
    return indices, counts


def _arrays(
    pooling: SessionPooling, entries: Sequence[Sequence[SessionMetrics]]
) -> tuple[FloatArray, FloatArray]:
    """(E, n) values and weights (NaN where a session has none)."""

    def number(result: SessionMetrics, path: Any) -> float:
        value = session_number(result, path) if result is not None else None
        return np.nan if value is None else value

    values = np.array(
        [[number(r, pooling.value) for r in sessions] for sessions in entries], dtype=np.float64
    )
    if pooling.weight is None:
        return values, np.ones_like(values)
    weights = np.array(
        [[number(r, pooling.weight) for r in sessions] for sessions in entries], dtype=np.float64
    )
    return values, weights


def _pool(
    pooling: SessionPooling,
    indices: bootstrap.IndexMatrix,
    counts: FloatArray,
    values: FloatArray,
    weights: FloatArray,
) -> FloatArray:
    match pooling.how:
        case Pooling.MEAN:
            return bootstrap.pooled_mean(counts, values)
        case Pooling.MEDIAN:
            return bootstrap.pooled_median(counts, values)
        case Pooling.WEIGHTED_MEAN:
            return bootstrap.pooled_weighted_mean(counts, values, weights)
        case Pooling.ROOT_MEAN_SQUARE:
            return bootstrap.pooled_rms(counts, values, weights)
        case Pooling.RATIO_OF_SUMS:
            return bootstrap.pooled_ratio_of_sums(counts, values, weights)
    raise ValueError(f"unknown pooling {pooling.how!r}")  # pragma: no cover - the enum is closed


def _pooling(metric_key: str) -> SessionPooling:
    pooling = METRICS[metric_key].pooling
    if pooling is None:
        raise ValueError(f"metric {metric_key!r} declares no session pooling: it has no rank confidence")
    return pooling


def _contributing(pooling: SessionPooling, values: FloatArray, weights: FloatArray) -> FloatArray:
    """(E,) the number of sessions that add to the pooled value (a value, and a positive weight)."""
    ok = np.isfinite(values)
    if pooling.weight is not None:
        ok &= np.isfinite(weights) & (weights > 0)
    counted: FloatArray = ok.sum(axis=1).astype(np.float64)
    return counted


def pooled_values(metric_key: str, entries: Sequence[Sequence[SessionMetrics]]) -> list[float | None]:
    """Each entry's pooled value from its session results, every session drawn once (the identity
    resample): what scoring stored as the aggregate."""
    if not entries:
        return []
    pooling = _pooling(metric_key)
    n = len(entries[0])
    values, weights = _arrays(pooling, entries)
    identity = np.arange(n, dtype=np.intp)[None, :]
    pooled = _pool(pooling, identity, np.ones((1, n)), values, weights)[:, 0]
    return [float(v) if np.isfinite(v) else None for v in pooled]


def rank_intervals(metric_key: str, entries: Sequence[Sequence[SessionMetrics]]) -> list[RankInterval]:
    """The interval of `metric_key` for each entry; `entries[e][j]` is entry e's result for the
    track's session j (the same session order for every entry)."""
    if not entries:
        return []
    n = len(entries[0])
    if any(len(sessions) != n for sessions in entries):
        raise ValueError("every entry needs one result (or None) per session of the track")
    pooling = _pooling(metric_key)
    values, weights = _arrays(pooling, entries)
    contributing = _contributing(pooling, values, weights)
    indices, counts = _draws(n)
    low = np.full(len(entries), np.nan)
    high = np.full(len(entries), np.nan)
    block = max(1, _BLOCK_ELEMENTS // (indices.shape[0] * n))
    for start in range(0, len(entries), block):
        part = slice(start, start + block)
        replicates = _pool(pooling, indices, counts, values[part], weights[part])
        low[part], high[part] = bootstrap.percentile_interval(replicates)
    out = []
    for e in range(len(entries)):
        if contributing[e] == 0:
            out.append(RankInterval(None, None, NOTE_NO_SESSION))
        elif contributing[e] == 1:
            out.append(RankInterval(None, None, NOTE_ONE_SESSION))
        elif not (np.isfinite(low[e]) and np.isfinite(high[e])):
            out.append(RankInterval(None, None, NOTE_UNDEFINED))
        else:
            out.append(RankInterval(float(low[e]), float(high[e])))
    return out
