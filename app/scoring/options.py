"""How a trajectory is scored: the option values of `drivebench evaluate` (DESIGN.md §4.2–4.6, §9).

The defaults are the benchmark's protocol (one-to-one association within 20 ms, 4-DOF `posyaw`
alignment, RPE over Δ = 2 s on ground-truth separations, KITTI drift lengths). Setting
`association=NEAREST, max_diff_s=0.01, rpe_pairs=CONSECUTIVE, rpe_pairs_from=EST` reproduces evo's
`evo_ape` / `evo_rpe` defaults.

Place recognition (DESIGN.md §4.8): `PlaceRecOptions`, the paper's defaults; here rather than in
`placerec.py` so that the evaluation (`placerec`) and absolute recall (`placerec_recall`) both read
them without importing each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from app.scoring.errors import PlaceRecognitionError, ScoringError
from app.scoring.placerec_model import DriftModel


class Alignment(StrEnum):
    """Transform applied to the estimate before errors are taken (§4.3)."""

    NONE = "none"
    SE3 = "se3"
    SIM3 = "sim3"
    POSYAW = "posyaw"
    ORIGIN = "origin"


class AssociationMethod(StrEnum):
    """How estimate poses are matched to reference poses by time (§4.2)."""

    ONE_TO_ONE = "one-to-one"
    NEAREST = "nearest"


class RpeUnit(StrEnum):
    """Unit of the RPE separation Δ: seconds, metres of path length, or frames (§4.5)."""

    SECONDS = "s"
    METRES = "m"
    FRAMES = "f"


class RpePairs(StrEnum):
    """`all`: every matched pose starts a pair; `consecutive`: evo's non-overlapping chain."""

    ALL = "all"
    CONSECUTIVE = "consecutive"


class PairsFrom(StrEnum):
    """Trajectory on which RPE separations (time, path length) are measured."""

    REF = "ref"
    EST = "est"


DEFAULT_DRIFT_LENGTHS_M: tuple[float, ...] = (10.0, 20.0, 50.0, 100.0, 200.0)

# Bounds on the option values. They are far beyond any meaningful setting and keep every quantity
# well inside int64 nanoseconds (9.2e18 ns = 292 years), so no option can overflow the arithmetic.
MAX_OFFSET_S = 1e6
"""|offset_s| <= this (11.6 days)."""
MAX_MAX_DIFF_S = 1e3
"""0 <= max_diff_s <= this."""
MAX_RPE_DELTA = 1e7
"""0 < rpe_delta <= this, in its unit (s, m or frames)."""
MIN_RPE_DELTA_S = 1e-9
"""Δ in seconds is rounded to int ns: below 1 ns it would be 0."""
MAX_DRIFT_LENGTH_M = 1e6
"""Drift segment lengths are in (0, this] metres."""


@dataclass(frozen=True)
class EvaluationOptions:
    """All knobs of one trajectory evaluation; validated on construction.

    `max_diff_s` and `offset_s` are seconds (offset is added to the estimate's timestamps before
    association); `rpe_delta` is in `rpe_unit`; `drift_lengths_m` are segment lengths in metres.
    Values are bounded (`MAX_OFFSET_S`, `MAX_MAX_DIFF_S`, `MAX_RPE_DELTA`, `MIN_RPE_DELTA_S`,
    `MAX_DRIFT_LENGTH_M`) so that no setting can overflow int64 nanoseconds.
    """

    align: Alignment = Alignment.POSYAW
    association: AssociationMethod = AssociationMethod.ONE_TO_ONE
    max_diff_s: float = 0.02
    offset_s: float = 0.0
    rpe_delta: float = 2.0
    rpe_unit: RpeUnit = RpeUnit.SECONDS
    rpe_pairs: RpePairs = RpePairs.ALL
    rpe_pairs_from: PairsFrom = PairsFrom.REF
    drift_lengths_m: tuple[float, ...] = DEFAULT_DRIFT_LENGTHS_M

    def __post_init__(self) -> None:
        # Accept plain strings (from YAML or JSON) but store the enums.
        for name, enum in (
            ("align", Alignment),
            ("association", AssociationMethod),
            ("rpe_unit", RpeUnit),
            ("rpe_pairs", RpePairs),
            ("rpe_pairs_from", PairsFrom),
        ):
            value = getattr(self, name)
            try:
                object.__setattr__(self, name, enum(value))
            except ValueError:
                choices = ", ".join(member.value for member in enum)
                raise ScoringError(f"option {name}: {value!r} is not one of {choices}") from None
        if not (0.0 <= self.max_diff_s <= MAX_MAX_DIFF_S):  # False for NaN
            raise ScoringError(
                f"option max_diff_s: must be in [0, {MAX_MAX_DIFF_S:g}] s, got {self.max_diff_s!r}"
            )
        if not (abs(self.offset_s) <= MAX_OFFSET_S):
            raise ScoringError(f"option offset_s: must be within ±{MAX_OFFSET_S:g} s, got {self.offset_s!r}")
        if not (0.0 < self.rpe_delta <= MAX_RPE_DELTA):
            raise ScoringError(
                f"option rpe_delta: must be in (0, {MAX_RPE_DELTA:g}] {self.rpe_unit.value}, "
                f"got {self.rpe_delta!r}"
            )
        if self.rpe_unit is RpeUnit.FRAMES and self.rpe_delta != int(self.rpe_delta):
            raise ScoringError(f"option rpe_delta: must be a whole number of frames, got {self.rpe_delta!r}")
        if self.rpe_unit is RpeUnit.SECONDS and self.rpe_delta < MIN_RPE_DELTA_S:
            raise ScoringError(
                f"option rpe_delta: {self.rpe_delta!r} s is below 1 ns, the resolution of timestamps"
            )
        lengths = tuple(float(x) for x in self.drift_lengths_m)
        if not lengths:
            raise ScoringError("option drift_lengths_m: needs at least one segment length")
        if any(not (0.0 < x <= MAX_DRIFT_LENGTH_M) for x in lengths):
            raise ScoringError(
                f"option drift_lengths_m: lengths must be in (0, {MAX_DRIFT_LENGTH_M:g}] m, got {lengths}"
            )
        if len(set(lengths)) != len(lengths):
            raise ScoringError(f"option drift_lengths_m: duplicate lengths in {lengths}")
        object.__setattr__(self, "drift_lengths_m", lengths)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready view (enum values as their strings)."""
        return {
            "align": self.align.value,
            "association": self.association.value,
            "max_diff_s": self.max_diff_s,
            "offset_s": self.offset_s,
            "rpe_delta": self.rpe_delta,
            "rpe_unit": self.rpe_unit.value,
            "rpe_pairs": self.rpe_pairs.value,
            "rpe_pairs_from": self.rpe_pairs_from.value,
            "drift_lengths_m": list(self.drift_lengths_m),
        }


EVO_COMPATIBLE = EvaluationOptions(
    association=AssociationMethod.NEAREST,
    max_diff_s=0.01,
    rpe_pairs=RpePairs.CONSECUTIVE,
    rpe_pairs_from=PairsFrom.EST,
)
"""evo's defaults for association and RPE pairing (alignment and Δ still to be chosen)."""


CHI2_3DOF_0975 = 9.348
"""Upper critical value of chi-square with 3 degrees of freedom at significance 0.025."""

RECALL_THRESHOLDS: tuple[tuple[float, float], ...] = ((0.25, 2.0), (0.5, 5.0), (5.0, 10.0))
"""(metres, degrees) of the long-term visual localization benchmark."""

RECALL_MIN_INLIERS = 3
"""Inlier localizations needed to estimate T_WG for absolute recall: one or two localizations
define a transform that grades them against themselves, however wrong they are."""


class PlaceRecMode(StrEnum):
    """How the chain test compares the Mahalanobis distance with the gate."""

    PAPER = "paper"  # sqrt(delta^T Sigma^-1 delta) > gate, as the authors do
    STRICT = "strict"  # delta^T Sigma^-1 delta > gate, the textbook chi-square test


@dataclass(frozen=True)
class PlaceRecOptions:
    """Options of the place-recognition evaluation; the defaults are the paper's.

    - `interval_m` Δ of s_PRF's bins (m); `gravity_deg` the gravity check's threshold (deg)
    - `mahalanobis_gate` λ_{3,0.025}; `drift_along_track` a, `drift_cross_track` b
    - `loc_sigma_xy_m`, `loc_var_theta_rad2`: one localization's covariance diag(σ², σ², var_θ)
    - `recall_thresholds` ((m, deg), ...); `query_tolerance_s` max |t_loc - t_query| for a
      localization to answer a query frame (half the 10 Hz image period)
    - `recall_gate_m`, `recall_gate_deg`: inlier gate of the robust T_WG estimate
    - `recall_min_inliers`: the minimum consensus, i.e. inlier localizations needed to estimate
      T_WG (default `RECALL_MIN_INLIERS`); with fewer, every query counts as not localized
    """

    mode: PlaceRecMode = PlaceRecMode.PAPER
    interval_m: float = 5.0
    gravity_deg: float = 15.0
    mahalanobis_gate: float = CHI2_3DOF_0975
    drift_along_track: float = 0.03
    drift_cross_track: float = 0.01
    loc_sigma_xy_m: float = 0.1
    loc_var_theta_rad2: float = 0.0076
    recall_thresholds: tuple[tuple[float, float], ...] = RECALL_THRESHOLDS
    query_tolerance_s: float = 0.05
    recall_gate_m: float = 1.0
    recall_gate_deg: float = 10.0
    recall_min_inliers: int = RECALL_MIN_INLIERS

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "mode", PlaceRecMode(self.mode))
        except ValueError:
            modes = ", ".join(m.value for m in PlaceRecMode)
            raise PlaceRecognitionError(f"option mode must be one of {modes}, got {self.mode!r}") from None
        positive = {
            "interval_m": self.interval_m,
            "gravity_deg": self.gravity_deg,
            "mahalanobis_gate": self.mahalanobis_gate,
            "loc_sigma_xy_m": self.loc_sigma_xy_m,
            "loc_var_theta_rad2": self.loc_var_theta_rad2,
            "recall_gate_m": self.recall_gate_m,
            "recall_gate_deg": self.recall_gate_deg,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise PlaceRecognitionError(f"option {name} must be a positive number, got {value!r}")
        for name, value in {
            "drift_along_track": self.drift_along_track,
            "drift_cross_track": self.drift_cross_track,
            "query_tolerance_s": self.query_tolerance_s,
        }.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise PlaceRecognitionError(f"option {name} must be a non-negative number, got {value!r}")
        if self.gravity_deg > 180.0:
            raise PlaceRecognitionError(f"option gravity_deg must be at most 180, got {self.gravity_deg!r}")
        if isinstance(self.recall_min_inliers, bool) or not isinstance(self.recall_min_inliers, int):
            raise PlaceRecognitionError(
                f"option recall_min_inliers must be an integer, got {self.recall_min_inliers!r}"
            )
        if self.recall_min_inliers < 1:
            raise PlaceRecognitionError(
                f"option recall_min_inliers must be at least 1, got {self.recall_min_inliers!r}"
            )
        for pair in self.recall_thresholds:
            if len(pair) != 2 or not all(math.isfinite(x) and x > 0 for x in pair):
                raise PlaceRecognitionError(f"recall threshold {pair!r} must be (metres > 0, degrees > 0)")

    @property
    def drift_model(self) -> DriftModel:
        return DriftModel(along_track=self.drift_along_track, cross_track=self.drift_cross_track)
