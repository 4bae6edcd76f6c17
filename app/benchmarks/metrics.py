"""The metric registry: every leaderboard metric and every track's table, declared once.

DESIGN §2 ("one owner per rule"), §4 (definitions), §5 (tracks and ranking). A `Metric` says what a
number is (key, label, unit, whether lower or higher is better, a one-line definition) and where it
lives:

- `source`: its path in the pooled results that scoring flattens (roots: `pooled` for trajectory
  tracks, the output of `pool_evaluations`; `paper` and `strict` for place recognition, the two
  modes' `pool_place_recognition`); None when scoring computes it or it is part of a larger field;
- `stored`: its path in the flat aggregate that scoring stores and the leaderboard reads;
- `session`: its path in one session's stored result (`evaluate --json` / `placerec --json` objects
  of DESIGN §9), where one exists.

A `TrackMetrics` per track kind lists the flat aggregate scoring writes (`aggregate`, in order), the
board's `columns`, the per-session board's `session_columns`, the metrics a track may rank by
(`rankable`, the first one being the default) and the per-session ranking metric.

Users: `app.submissions.scoring` (flattening, rank value), `app.leaderboard` (columns, ranking
direction, CSV), `app.benchmarks` (`rank_by` validation, the track's direction in the API),
`app.client` (the CLI's result table), and the pages and metrics page to come.

Pure: the standard library and `TrackKind` only, so the CLI client can import it cheaply.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from types import MappingProxyType
from typing import Any

from app.benchmarks.kinds import TrackKind

KeyPath = tuple[str | int, ...]
"""Dict keys and list indices from the root of a results object to a value."""


class Better(StrEnum):
    LOWER = "lower"
    HIGHER = "higher"


def lookup(data: Any, path: KeyPath) -> Any:
    """The value at `path` in nested dicts and lists; None where a step is missing."""
    node = data
    for step in path:
        if isinstance(step, int):
            if not isinstance(node, list | tuple) or not 0 <= step < len(node):
                return None
            node = node[step]
        else:
            if not isinstance(node, Mapping):
                return None
            node = node.get(step)
    return node


class Pooling(StrEnum):
    """How scoring pools a metric's session values into the entry's aggregate (DESIGN §4-§5): what
    the rank-confidence bootstrap recomputes on every resample of the sessions. `v` is the session
    value at `SessionPooling.value`, `w` its weight at `SessionPooling.weight`; sessions without a
    value (failed, or undefined there, e.g. s_PRF) are left out, as scoring leaves them out."""

    MEAN = "mean"  # Σ v / (number of sessions with a value)
    MEDIAN = "median"  # the median of the session values
    WEIGHTED_MEAN = "weighted_mean"  # Σ w·v / Σ w: the mean over the items (segments) of all sessions
    ROOT_MEAN_SQUARE = "rms"  # sqrt(Σ w·v² / Σ w): an RMSE (v) over all w items of all sessions
    RATIO_OF_SUMS = "ratio_of_sums"  # Σ v / Σ w: e.g. Σ N_tp / Σ L


WILDCARD = "*"
"""A `SessionPooling.weight` step that sums the rest of the path over every item of a list."""


@dataclass(frozen=True)
class SessionPooling:
    """Where a metric's sufficient statistics are in one session's stored result and how they pool."""

    how: Pooling
    value: KeyPath
    weight: KeyPath | None = None  # WEIGHTED_MEAN, ROOT_MEAN_SQUARE, RATIO_OF_SUMS

    def __post_init__(self) -> None:
        needs_weight = self.how not in (Pooling.MEAN, Pooling.MEDIAN)
        if needs_weight != (self.weight is not None):
            raise ValueError(f"pooling {self.how}: weight {'required' if needs_weight else 'not used'}")


def session_number(result: Any, path: KeyPath) -> float | None:
    """The finite number at `path` in one session's result (a `WILDCARD` step sums over a list's
    items); None when it is missing, not a number or not finite."""
    if WILDCARD in path:
        star = path.index(WILDCARD)
        items = lookup(result, path[:star])
        if not isinstance(items, list | tuple):
            return None
        parts = [session_number(item, path[star + 1 :]) for item in items]
        return None if any(p is None for p in parts) else float(sum(p for p in parts if p is not None))
    value = lookup(result, path)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class Metric:
    key: str
    label: str
    unit: str
    # None: a fact about the input (a length), not a score; such a metric is never a column.
    better: Better | None
    definition: str
    source: KeyPath | None = None
    session: KeyPath | None = None
    stored: KeyPath = ()  # () stands for (key,)
    # How the aggregate pools the sessions (every rankable metric has one: the rank confidence).
    pooling: SessionPooling | None = None

    def __post_init__(self) -> None:
        if not self.stored:
            object.__setattr__(self, "stored", (self.key,))

    @property
    def higher_is_better(self) -> bool:
        return self.better is Better.HIGHER


@dataclass(frozen=True)
class Column:
    """A metric shown in a table: `path` is where its value is in the row's results (the stored
    aggregate on a track's board, one session's result on a per-session board)."""

    key: str
    label: str
    unit: str
    better: Better
    path: KeyPath

    @property
    def higher_is_better(self) -> bool:
        return self.better is Better.HIGHER

    def value(self, results: Mapping[str, Any] | None) -> Any:
        return lookup(results, self.path) if results is not None else None


@dataclass(frozen=True)
class AggregateField:
    """One top-level entry of the flat aggregate: its key and where scoring takes it from
    (None: scoring computes it and hands it to `flatten_trajectory`)."""

    key: str
    source: KeyPath | None


# ---- the metrics ---------------------------------------------------------------------------------

ROBUSTNESS = "robustness"
_AUC = "auc"
RECALL_PERCENT = "recall_percent"
POOLED = "pooled"
POOLED_STRICT = "pooled_strict"
# The absolute-recall thresholds (m, deg) of the long-term visual localization benchmark (§4.8), in
# the order of `recall.percent`: the scorer's `RECALL_THRESHOLDS`, restated so that this module stays
# free of numpy (a test holds the two equal).
RECALL_THRESHOLDS = ((0.25, 2.0), (0.5, 5.0), (5.0, 10.0))

_LOWER, _HIGHER = Better.LOWER, Better.HIGHER
# A session's drift segments, all lengths: the weight of its drift in the pooled mean (§4.6).
_SEGMENTS: KeyPath = ("drift", "per_length", WILDCARD, "segments")

_TRAJECTORY_METRICS = (
    Metric(
        "t_err_pct",
        "t_err",
        "%",
        _LOWER,
        "drift: translation error per segment length, over the track's segment lengths (10-200 m "
        "by default), pooled over all segments of all sessions (§4.6)",
        source=("pooled", "drift", "t_err_pct"),
        session=("drift", "t_err_pct"),
        pooling=SessionPooling(Pooling.WEIGHTED_MEAN, ("drift", "t_err_pct"), _SEGMENTS),
    ),
    Metric(
        "r_err_deg_per_m",
        "r_err",
        "deg/m",
        _LOWER,
        "drift: rotation error per segment length, pooled like t_err (§4.6)",
        source=("pooled", "drift", "r_err_deg_per_m"),
        session=("drift", "r_err_deg_per_m"),
        pooling=SessionPooling(Pooling.WEIGHTED_MEAN, ("drift", "r_err_deg_per_m"), _SEGMENTS),
    ),
    Metric(
        "ate_rmse_m",
        "ATE RMSE",
        "m",
        _LOWER,
        "absolute trajectory error after alignment: RMSE per session, mean over sessions (§4.4)",
        source=("pooled", "ate", "rmse_mean"),
        session=("ate", "trans", "rmse"),
        pooling=SessionPooling(Pooling.MEAN, ("ate", "trans", "rmse")),
    ),
    Metric(
        "ate_median_m",
        "median ATE RMSE",
        "m",
        _LOWER,
        "median over sessions of the per-session ATE RMSE (§4.4)",
        source=("pooled", "ate", "rmse_median"),
        pooling=SessionPooling(Pooling.MEDIAN, ("ate", "trans", "rmse")),
    ),
    Metric(
        "ate_rot_deg",
        "rotation ATE RMSE",
        "deg",
        _LOWER,
        "rotation ATE (geodesic angle) RMSE over all matched poses of all sessions (§4.4)",
        source=("pooled", "ate", "rot_deg", "rmse"),
        session=("ate", "rot_deg", "rmse"),
    ),
    Metric(
        "rte_m",
        "RTE (Δ)",
        "m",
        _LOWER,
        "relative translation error over Δ (2 s by default), RMSE over all pairs (§4.5)",
        source=("pooled", "rpe", "trans", "rmse"),
        session=("rpe", "trans", "rmse"),
        pooling=SessionPooling(Pooling.ROOT_MEAN_SQUARE, ("rpe", "trans", "rmse"), ("rpe", "trans", "n")),
    ),
    Metric(
        "rre_deg",
        "RRE (Δ)",
        "deg",
        _LOWER,
        "relative rotation error over Δ, RMSE over all pairs (§4.5)",
        source=("pooled", "rpe", "rot_deg", "rmse"),
        session=("rpe", "rot_deg", "rmse"),
        pooling=SessionPooling(Pooling.ROOT_MEAN_SQUARE, ("rpe", "rot_deg", "rmse"), ("rpe", "rot_deg", "n")),
    ),
    # The lengths have always been published as "higher is better"; the API keeps that.
    Metric(
        "length_ref_m",
        "L_ref",
        "m",
        _HIGHER,
        "reference path length over the matched poses, summed over sessions (§4.7)",
        source=("pooled", "length", "ref_m"),
        session=("length", "ref_m"),
    ),
    Metric(
        "length_est_m",
        "L_est",
        "m",
        _HIGHER,
        "estimated path length over the matched poses, summed over sessions (§4.7)",
        source=("pooled", "length", "est_m"),
        session=("length", "est_m"),
    ),
    Metric(
        "coverage",
        "coverage",
        "",
        _HIGHER,
        "matched poses / ground-truth poses, over all sessions (§4.2)",
        source=("pooled", "coverage"),
        session=("coverage",),
    ),
    Metric(
        "robustness_auc",
        "robustness AUC",
        "",
        _HIGHER,
        "area under the curve of the fraction of sessions whose ATE RMSE is below each of the "
        "track's thresholds, normalised to [0, 1] (ETH3D-style)",
        stored=(ROBUSTNESS, _AUC),
    ),
)

_PLACEREC_METRICS = (
    Metric(
        "n_tp_per_m",
        "N_tp / L",
        "1/m",
        _HIGHER,
        "true positives per metre of reference path, pooled: sum of N_tp / sum of L (§4.8)",
        source=("paper", "n_tp_per_m"),
        session=("n_tp_per_m",),
        pooling=SessionPooling(Pooling.RATIO_OF_SUMS, ("n_tp",), ("length_m",)),
    ),
    Metric(
        "n_tp_per_s",
        "N_tp / t_n",
        "1/s",
        _HIGHER,
        "true positives per second of reference time, pooled: sum of N_tp / sum of t_n (§4.8)",
        source=("paper", "n_tp_per_s"),
        session=("n_tp_per_s",),
        pooling=SessionPooling(Pooling.RATIO_OF_SUMS, ("n_tp",), ("duration_s",)),
    ),
    Metric(
        "s_prf",
        "s_PRF",
        "",
        _LOWER,
        "spread of the true positives along the path: std / mean of their counts in 5 m bins "
        "(eq. 6), mean over the session pairs where it is defined (§4.8)",
        source=("paper", "s_prf_mean"),
        session=("s_prf",),
        pooling=SessionPooling(Pooling.MEAN, ("s_prf",)),
    ),
    Metric(
        "n_p",
        "N_p",
        "",
        _HIGHER,
        "number of localizations, summed over the session pairs (§4.8)",
        source=("paper", "n_p"),
        session=("n_p",),
    ),
    Metric(
        "n_fp",
        "N_fp",
        "",
        _LOWER,
        "false positives: gravity failures + failed chain pairs / 2, summed over the pairs (§4.8)",
        source=("paper", "n_fp"),
        session=("n_fp",),
    ),
    Metric(
        "n_tp",
        "N_tp",
        "",
        _HIGHER,
        "true positives: N_p - N_fp, summed over the session pairs (§4.8)",
        source=("paper", "n_tp"),
        session=("n_tp",),
    ),
    Metric(
        "length_m",
        "L",
        "m",
        None,
        "reference path length, summed over the session pairs (§4.8)",
        source=("paper", "length_m"),
        session=("length_m",),
    ),
    Metric(
        "strict_n_tp_per_m",
        "strict N_tp / L",
        "1/m",
        _HIGHER,
        "N_tp / L with the textbook chain test (δᵀΣ⁻¹δ > 9.348) instead of the paper's (§4.8)",
        source=("strict", "n_tp_per_m"),
    ),
    Metric(
        "strict_n_fp",
        "strict N_fp",
        "",
        _LOWER,
        "N_fp with the textbook chain test (§4.8)",
        source=("strict", "n_fp"),
    ),
    *(
        Metric(
            f"recall_{i}",
            f"recall ({position_m:g} m, {angle_deg:g}°)",
            "%",
            _HIGHER,
            f"absolute recall: query frames localized within {position_m:g} m and {angle_deg:g}° "
            "after a consensus map-to-world alignment, pooled over all query frames (§4.8)",
            stored=(RECALL_PERCENT, i),
            session=("recall", "percent", i),
        )
        for i, (position_m, angle_deg) in enumerate(RECALL_THRESHOLDS)
    ),
)

METRICS: Mapping[str, Metric] = MappingProxyType(
    {m.key: m for m in (*_TRAJECTORY_METRICS, *_PLACEREC_METRICS)}
)


def robustness(thresholds_m: list[float], fraction_below: list[float], auc: float) -> dict[str, Any]:
    """The stored `robustness` field: fraction of sessions under each ATE threshold and its area."""
    return {"ate_thresholds_m": thresholds_m, "fraction_below": fraction_below, _AUC: auc}


# ---- the tracks ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackMetrics:
    kind: TrackKind
    aggregate: tuple[AggregateField, ...]
    columns: tuple[Column, ...]
    session_columns: tuple[Column, ...]
    rankable: tuple[str, ...]  # the first is the default `rank_by`
    session_rank_by: str | None  # None: the per-session board ranks by the track's own `rank_by`

    @property
    def rank_by(self) -> str:
        return self.rankable[0]

    def session_rank_key(self, track_rank_by: str) -> str:
        return self.session_rank_by or track_rank_by


def _column(key: str, label: str | None = None) -> Column:
    """A board column: the value at the metric's place in the stored aggregate."""
    metric = METRICS[key]
    if metric.better is None:
        raise ValueError(f"metric {key!r} has no better direction and cannot be a column")
    return Column(key, label or metric.label, metric.unit, metric.better, metric.stored)


def _session_column(key: str) -> Column:
    """A per-session board column: the value at the metric's place in one session's result."""
    metric = METRICS[key]
    if metric.better is None or metric.session is None:
        raise ValueError(f"metric {key!r} has no per-session value with a direction")
    return Column(key, metric.label, metric.unit, metric.better, metric.session)


def _fields(*keys: str) -> tuple[AggregateField, ...]:
    return tuple(AggregateField(key, METRICS[key].source) for key in keys)


_TRAJECTORY_AGGREGATE = (
    *_fields(
        "t_err_pct",
        "r_err_deg_per_m",
        "ate_rmse_m",
        "ate_median_m",
        "ate_rot_deg",
        "rte_m",
        "rre_deg",
        "length_ref_m",
        "length_est_m",
        "coverage",
    ),
    AggregateField(ROBUSTNESS, None),
    AggregateField(POOLED, ("pooled",)),
)
_TRAJECTORY_SESSION_COLUMNS = tuple(
    _session_column(k) for k in ("t_err_pct", "r_err_deg_per_m", "ate_rmse_m", "rte_m", "rre_deg", "coverage")
)

TRACKS: Mapping[TrackKind, TrackMetrics] = MappingProxyType(
    {
        TrackKind.ODOMETRY: TrackMetrics(
            kind=TrackKind.ODOMETRY,
            aggregate=_TRAJECTORY_AGGREGATE,
            columns=tuple(
                _column(k)
                for k in (
                    "t_err_pct",
                    "r_err_deg_per_m",
                    "ate_rmse_m",
                    "rte_m",
                    "rre_deg",
                    "length_ref_m",
                    "length_est_m",
                    "coverage",
                )
            ),
            session_columns=_TRAJECTORY_SESSION_COLUMNS,
            rankable=("t_err_pct", "r_err_deg_per_m", "ate_rmse_m", "rte_m", "rre_deg"),
            session_rank_by="t_err_pct",
        ),
        TrackKind.MAPPING: TrackMetrics(
            kind=TrackKind.MAPPING,
            aggregate=_TRAJECTORY_AGGREGATE,
            columns=(
                _column("ate_rmse_m", "mean ATE RMSE"),
                *(
                    _column(k)
                    for k in ("ate_median_m", "rte_m", "rre_deg", "robustness_auc", "t_err_pct", "coverage")
                ),
            ),
            session_columns=_TRAJECTORY_SESSION_COLUMNS,
            rankable=("ate_rmse_m", "ate_median_m", "t_err_pct", "rte_m", "rre_deg"),
            session_rank_by="ate_rmse_m",
        ),
        TrackKind.PLACE_RECOGNITION: TrackMetrics(
            kind=TrackKind.PLACE_RECOGNITION,
            aggregate=(
                *_fields(
                    "n_tp_per_m",
                    "n_tp_per_s",
                    "s_prf",
                    "n_p",
                    "n_fp",
                    "n_tp",
                    "length_m",
                    "strict_n_tp_per_m",
                    "strict_n_fp",
                ),
                AggregateField(RECALL_PERCENT, ("paper", "recall", "percent")),
                AggregateField(POOLED, ("paper",)),
                AggregateField(POOLED_STRICT, ("strict",)),
            ),
            columns=tuple(
                _column(k)
                for k in (
                    "n_tp_per_m",
                    "n_tp_per_s",
                    "s_prf",
                    "n_p",
                    "n_fp",
                    "n_tp",
                    "strict_n_tp_per_m",
                    "recall_0",
                    "recall_1",
                    "recall_2",
                )
            ),
            session_columns=tuple(
                _session_column(k) for k in ("n_tp_per_m", "n_tp_per_s", "s_prf", "n_p", "n_fp", "n_tp")
            ),
            rankable=("n_tp_per_m", "n_tp_per_s", "s_prf"),
            session_rank_by=None,
        ),
    }
)

# Views by name, for the code that asks one question of the registry.
COLUMNS: Mapping[TrackKind, tuple[Column, ...]] = MappingProxyType({k: t.columns for k, t in TRACKS.items()})
SESSION_COLUMNS: Mapping[TrackKind, tuple[Column, ...]] = MappingProxyType(
    {k: t.session_columns for k, t in TRACKS.items()}
)
DEFAULT_RANK_BY: Mapping[TrackKind, str] = MappingProxyType({k: t.rank_by for k, t in TRACKS.items()})
RANK_METRICS_BY_KIND: Mapping[TrackKind, frozenset[str]] = MappingProxyType(
    {k: frozenset(t.rankable) for k, t in TRACKS.items()}
)
RANK_METRICS: Mapping[str, bool] = MappingProxyType(
    {key: METRICS[key].higher_is_better for t in TRACKS.values() for key in t.rankable}
)
"""Every metric a track may rank by → whether higher is better."""


def _flatten(
    fields: tuple[AggregateField, ...], sources: Mapping[str, Any], computed: Mapping[str, Any]
) -> dict[str, Any]:
    wanted = {f.key for f in fields if f.source is None}
    if set(computed) != wanted:
        raise ValueError(f"this aggregate computes {sorted(wanted)}, got {sorted(computed)}")
    return {f.key: lookup(sources, f.source) if f.source is not None else computed[f.key] for f in fields}


def flatten_trajectory(pooled: Mapping[str, Any], robustness: Mapping[str, Any]) -> dict[str, Any]:
    """The flat aggregate of an odometry or mapping entry (both store the same fields), from
    `pool_evaluations`' dict and the computed `robustness` field (see `robustness()`)."""
    return _flatten(_TRAJECTORY_AGGREGATE, {"pooled": pooled}, {ROBUSTNESS: robustness})


def flatten_place_recognition(paper: Mapping[str, Any], strict: Mapping[str, Any]) -> dict[str, Any]:
    """The flat aggregate of a place-recognition entry from both modes' `pool_place_recognition`."""
    fields = TRACKS[TrackKind.PLACE_RECOGNITION].aggregate
    return _flatten(fields, {"paper": paper, "strict": strict}, {})


def stored_value(metrics: Mapping[str, Any], key: str) -> Any:
    """The value of metric `key` in a stored aggregate (None when absent)."""
    return lookup(metrics, METRICS[key].stored)


def result_table_paths() -> tuple[str, ...]:
    """Dotted paths of the columns of every per-session board, then of every board, in registry
    order without repeats: what a plain-text table of a submission's results shows first."""
    paths: list[str] = []
    for track in TRACKS.values():
        for column in (*track.session_columns, *track.columns):
            dotted = ".".join(str(step) for step in column.path)
            if dotted not in paths:
                paths.append(dotted)
    return tuple(paths)
