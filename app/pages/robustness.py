"""The mapping board's robustness figure, laid out for an inline SVG (no script, no style
attributes: the template draws it with SVG presentation attributes).

The x axis places the track's ATE thresholds equally spaced (the robustness AUC weighs every
threshold equally: the mean of the fractions, docs/metrics-ranking.md); the y axis is the fraction
of sessions below each threshold, 0 to 1, the points joined by lines. Each curve has its own
colour (Okabe-Ito, readable with colour-vision deficiencies) and its own dash pattern, so curves
are told apart without colour too.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

WIDTH, HEIGHT = 640, 300
LEFT, RIGHT, TOP, BOTTOM = 60, 20, 16, 52
COLOURS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9")
DASHES = ("none", "8 4", "2 3", "10 3 2 3", "4 4", "1 2")
Y_TICKS = (0.0, 0.25, 0.5, 0.75, 1.0)


@dataclass(frozen=True)
class Tick:
    position: float
    label: str


@dataclass(frozen=True)
class Curve:
    rank: int
    submission_id: int
    method_name: str
    colour: str
    dash: str
    points: str  # "x,y x,y ..." for <polyline points>
    markers: tuple[tuple[float, float], ...]
    fraction_below: tuple[float, ...]
    auc: float | None


@dataclass(frozen=True)
class RobustnessFigure:
    width: int
    height: int
    left: int
    right: int  # x of the plot's right edge
    top: int
    bottom: int  # y of the plot's bottom edge
    x_ticks: tuple[Tick, ...]
    y_ticks: tuple[Tick, ...]
    thresholds_m: tuple[float, ...]
    curves: tuple[Curve, ...]


def _x(i: int, n: int) -> float:
    span = WIDTH - LEFT - RIGHT
    return LEFT + (span * i / (n - 1) if n > 1 else span / 2)


def _y(fraction: float) -> float:
    return TOP + (HEIGHT - TOP - BOTTOM) * (1.0 - fraction)


def robustness_figure(data: Mapping[str, Any] | None) -> RobustnessFigure | None:
    """The figure of `leaderboard.service.robustness_curves`' result; None without a curve."""
    if not data or not data["curves"]:
        return None
    thresholds = tuple(float(t) for t in data["thresholds_m"])
    n = len(thresholds)
    curves = []
    for i, c in enumerate(data["curves"]):
        if len(c["fraction_below"]) != n:
            continue  # scored against other thresholds (the track's rules changed since)
        fractions = tuple(float(f) for f in c["fraction_below"])
        markers = tuple((round(_x(k, n), 2), round(_y(f), 2)) for k, f in enumerate(fractions))
        curves.append(
            Curve(
                rank=int(c["rank"]),
                submission_id=int(c["submission_id"]),
                method_name=str(c["method_name"]),
                colour=COLOURS[i % len(COLOURS)],
                dash=DASHES[i % len(DASHES)],
                points=" ".join(f"{x:g},{y:g}" for x, y in markers),
                markers=markers,
                fraction_below=fractions,
                auc=c["auc"],
            )
        )
    if not curves:
        return None
    return RobustnessFigure(
        width=WIDTH,
        height=HEIGHT,
        left=LEFT,
        right=WIDTH - RIGHT,
        top=TOP,
        bottom=HEIGHT - BOTTOM,
        x_ticks=tuple(Tick(round(_x(k, n), 2), f"{t:g}") for k, t in enumerate(thresholds)),
        y_ticks=tuple(Tick(round(_y(f), 2), f"{f:g}") for f in Y_TICKS),
        thresholds_m=thresholds,
        curves=tuple(curves),
    )
