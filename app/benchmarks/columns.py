"""The leaderboard's columns per track kind: key, label, unit and direction, and where each value
sits in the stored results (pure: no database)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import Any

from app.benchmarks.spec import TrackKind


@dataclass(frozen=True)
class Column:
    key: str
    label: str
    unit: str
    higher_is_better: bool


COLUMNS: dict[TrackKind, tuple[Column, ...]] = {
    TrackKind.ODOMETRY: (
        Column("t_err_pct", "t_err", "%", False),
        Column("r_err_deg_per_m", "r_err", "deg/m", False),
        Column("ate_rmse_m", "ATE RMSE", "m", False),
        Column("rte_m", "RTE (Δ)", "m", False),
        Column("rre_deg", "RRE (Δ)", "deg", False),
        Column("length_ref_m", "L_ref", "m", True),
        Column("length_est_m", "L_est", "m", True),
        Column("coverage", "coverage", "", True),
    ),
    TrackKind.MAPPING: (
        Column("ate_rmse_m", "mean ATE RMSE", "m", False),
        Column("ate_median_m", "median ATE RMSE", "m", False),
        Column("rte_m", "RTE (Δ)", "m", False),
        Column("rre_deg", "RRE (Δ)", "deg", False),
        Column("robustness_auc", "robustness AUC", "", True),
        Column("t_err_pct", "t_err", "%", False),
        Column("coverage", "coverage", "", True),
    ),
    TrackKind.PLACE_RECOGNITION: (
        Column("n_tp_per_m", "N_tp / L", "1/m", True),
        Column("n_tp_per_s", "N_tp / t_n", "1/s", True),
        Column("s_prf", "s_PRF", "", False),
        Column("n_p", "N_p", "", True),
        Column("n_fp", "N_fp", "", False),
        Column("strict_n_tp_per_m", "strict N_tp / L", "1/m", True),
        Column("recall_0", "recall (0.25 m, 2°)", "%", True),
        Column("recall_1", "recall (0.5 m, 5°)", "%", True),
        Column("recall_2", "recall (5 m, 10°)", "%", True),
    ),
}


def column_values(kind: TrackKind, metrics: dict[str, Any]) -> dict[str, Any]:
    """The flat values of a track's columns from an aggregate's metrics."""
    values: dict[str, Any] = {}
    for column in COLUMNS[kind]:
        if column.key == "robustness_auc":
            values[column.key] = (metrics.get("robustness") or {}).get("auc")
        elif column.key.startswith("recall_"):
            percent = metrics.get("recall_percent") or []
            index = int(column.key.removeprefix("recall_"))
            values[column.key] = percent[index] if index < len(percent) else None
        else:
            values[column.key] = metrics.get(column.key)
    return values


def sort_key(
    complete: bool, value: float | None, higher_is_better: bool, created_at: datetime, submission_id: int
) -> tuple[Any, ...]:
    """Ascending key: complete first; better value first; missing value last; earlier first."""
    if value is None:
        return (not complete, 1, 0.0, created_at, submission_id)
    return (not complete, 0, -value if higher_is_better else value, created_at, submission_id)


def metric_at(metrics: dict[str, Any], path: tuple[str, ...]) -> Any:
    """The value at `path` in nested result metrics, or None where the path is absent."""
    node: Any = metrics
    for key in path:
        if not isinstance(node, dict):
            return None
        node = node.get(key)
    return node


SESSION_COLUMNS: dict[TrackKind, tuple[tuple[Column, tuple[str, ...]], ...]] = {
    kind: cols
    for kinds, cols in (
        (
            (TrackKind.ODOMETRY, TrackKind.MAPPING),
            (
                (Column("t_err_pct", "t_err", "%", False), ("drift", "t_err_pct")),
                (Column("r_err_deg_per_m", "r_err", "deg/m", False), ("drift", "r_err_deg_per_m")),
                (Column("ate_rmse_m", "ATE RMSE", "m", False), ("ate", "trans", "rmse")),
                (Column("rte_m", "RTE (Δ)", "m", False), ("rpe", "trans", "rmse")),
                (Column("rre_deg", "RRE (Δ)", "deg", False), ("rpe", "rot_deg", "rmse")),
                (Column("coverage", "coverage", "", True), ("coverage",)),
            ),
        ),
        (
            (TrackKind.PLACE_RECOGNITION,),
            (
                (Column("n_tp_per_m", "N_tp / L", "1/m", True), ("n_tp_per_m",)),
                (Column("n_tp_per_s", "N_tp / t_n", "1/s", True), ("n_tp_per_s",)),
                (Column("s_prf", "s_PRF", "", False), ("s_prf",)),
                (Column("n_p", "N_p", "", True), ("n_p",)),
                (Column("n_fp", "N_fp", "", False), ("n_fp",)),
            ),
        ),
    )
    for kind in kinds
}
SESSION_RANK_BY = {TrackKind.ODOMETRY: "t_err_pct", TrackKind.MAPPING: "ate_rmse_m"}
