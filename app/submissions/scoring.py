"""Scoring one submission against the hidden ground truth, in three steps (DESIGN §6).

1. **Read** (`load_inputs`, one short read-only transaction): the stored archive, the track's
   rules, the current ground-truth version and, per session, everything the scorer needs, each
   loaded once: the hidden ground truth, the image timestamps (a KITTI file's times, the
   place-recognition query frames) and the wheel odometry (a place-recognition reference).
2. **Compute** (`compute_scores`, no database, no transaction held): parse every file first — one
   bad file → `rejected` with the scorer's file/line message and no results (deterministic: the
   task must not retry) — then score each session with the scorer of the track's kind:
   `_score_trajectories` (odometry and mapping: `evaluate_trajectory` with the track's
   `EvaluationOptions`, Sim(3) on a mapping track for a method declared `monocular` or whose
   setting is plain `mono`) or `_score_place_recognition` (`evaluate_place_recognition` in paper
   mode and in strict mode, absolute recall computed once). A session the scorer cannot score (no
   match, degenerate alignment) is stored as failed and makes the entry incomplete.
3. **Write** (`write_scores`, one short transaction that takes the write lock): re-checks that this
   worker still holds the lease (`lifecycle.held_lease`; if the sweeper re-queued it, another
   worker took it, or its owner withdrew it, nothing is written: `lease-lost`), then stores the
   per-session rows (with error series blobs) and one aggregate row keyed by (submission,
   gt_version, scorer_version) — a re-run for the same versions replaces that set, so there is
   always exactly one; other versions' rows stay as history — and marks the submission `scored`.

4. **Figures** (`draw_figures`, then `app.submissions.figures.store_figures` in a second short
   transaction, only after a `scored` write): each session's PNGs, drawn from the inputs the
   compute step built under the ground-truth policy (`app.plots.inputs`: a hidden session's
   positions are dropped there). The scores are committed first and never wait for a figure; a
   figure that fails to draw or store is logged and missing, the scores stand.

So SQLite's write lock is held only for the claim and the final writes, never while computing.
The worker runs the steps in their own transactions (`score_claimed`, after a committed claim);
`score_submission(db, ...)` runs claim and all three steps in the caller's session (tests, the
benchmark script). Neither commits. Infrastructure errors (database, storage) propagate so that
the task can retry. Every state change goes through `app.submissions.lifecycle`.
"""

from __future__ import annotations

import json
import logging
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from datetime import datetime
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy.orm import Session

from app.benchmarks import metrics as metric_registry
from app.benchmarks import service as benchmarks
from app.benchmarks.repository import BenchmarkRepository
from app.benchmarks.spec import TrackKind
from app.core import storage
from app.core.db import Database, lock_for_write
from app.core.settings import Settings, get_settings
from app.models import (
    AggregateResult,
    SessionResult,
    TrackSession,
    utcnow,
)
from app.plots.figures import RenderedFigure, draw_session
from app.plots.inputs import SessionPlots, placerec_plots, trajectory_plots
from app.scoring import SCORER_VERSION
from app.scoring.errors import AssociationError, InvalidTrajectoryFile, ScoringError
from app.scoring.evaluation import TrajectoryEvaluation, evaluate_trajectory, pool_evaluations
from app.scoring.formats import TrajectoryFormat, parse_trajectory
from app.scoring.json_safe import json_safe as _json_safe
from app.scoring.placerec import (
    PlaceRecMode,
    PlaceRecResult,
    evaluate_place_recognition,
    odometry_reference,
    pool_place_recognition,
)
from app.scoring.placerec_recall import select_query_frames
from app.scoring.trajectory import NS_PER_S, Trajectory
from app.scoring.types import IntArray
from app.submissions import archive, lifecycle, standings
from app.submissions import figures as result_figures
from app.submissions.lifecycle import ScoreOutcome
from app.submissions.repository import SubmissionRepository

log = logging.getLogger(__name__)

MONOCULAR_SETTINGS = frozenset({"mono", "monocular", "scale-free", "mono-scale-free"})

__all__ = [
    "ScoreOutcome",
    "ScoringInputs",
    "claim_submission",
    "compute_scores",
    "draw_figures",
    "is_monocular",
    "load_inputs",
    "score_claimed",
    "score_submission",
    "write_scores",
]


# ---- 1. read -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class SessionInputs:
    """One session of the track, as the scorer needs it (plain values: no ORM object, no session).

    `groundtruth`: T_WC of the current version (None when the track's scorer does not use it);
    `image_t_ns` (N,): image timestamps, loaded when a KITTI file or the query frames need them;
    `odometry`: the recorded wheel odometry, for a place-recognition track scored against it."""

    session_id: int
    name: str
    mapping_session: str | None
    groundtruth: Trajectory | None
    image_t_ns: IntArray | None
    odometry: Trajectory | None
    shows_groundtruth: bool = False  # figures may draw its ground truth (DESIGN §7)


@dataclass(frozen=True)
class ScoringInputs:
    """Everything one scoring run reads from the database, read in one short transaction."""

    submission_id: int
    worker_id: str
    archive_bytes: bytes = field(repr=False)
    archive_filename: str
    format: TrajectoryFormat
    kind: TrackKind
    spec: Any  # the track's TrackSpec
    limits: archive.ArchiveLimits
    monocular: bool
    gt_version_id: int
    gt_version: int
    sessions: tuple[SessionInputs, ...]


def load_inputs(db: Session, submission_id: int, *, worker_id: str, settings: Settings) -> ScoringInputs:
    """Read the inputs of one claimed submission (reads only; the caller's transaction)."""
    submission = SubmissionRepository(db).get(submission_id)
    if submission is None:
        raise LookupError(f"no submission {submission_id}")
    track = submission.track
    spec = benchmarks.track_spec(track)
    kind = TrackKind(track.kind)
    bench = BenchmarkRepository(db)
    version = bench.current_gt_version(track.benchmark_id)
    if version is None:
        raise LookupError(f"benchmark of submission {submission.id} has no ground-truth version")
    fmt = TrajectoryFormat(submission.format)
    placerec = kind is TrackKind.PLACE_RECOGNITION
    on_odometry = placerec and spec.place_recognition.reference != "groundtruth"
    sessions = []
    for entry in bench.track_entries(track.id):
        session = entry.session
        needs_images = placerec or fmt is TrajectoryFormat.KITTI
        sessions.append(
            SessionInputs(
                session_id=session.id,
                name=session.name,
                mapping_session=_mapping_session(entry),
                groundtruth=None if on_odometry else benchmarks.load_groundtruth(db, version.id, session.id),
                image_t_ns=benchmarks.load_image_timestamps(db, session) if needs_images else None,
                odometry=benchmarks.load_odometry(db, session) if on_odometry else None,
                shows_groundtruth=benchmarks.shows_groundtruth(session),
            )
        )
    method = submission.method
    _, limits = archive.archive_limits(settings, track)
    return ScoringInputs(
        submission_id=submission.id,
        worker_id=worker_id,
        archive_bytes=storage.read_bytes(db, submission.archive_file_id),
        archive_filename=submission.archive_filename,
        format=fmt,
        kind=kind,
        spec=spec,
        limits=limits,
        monocular=kind is TrackKind.MAPPING and (method.monocular or is_monocular(method.setting)),
        gt_version_id=version.id,
        gt_version=version.number,
        sessions=tuple(sessions),
    )


def _mapping_session(entry: TrackSession) -> str | None:
    return entry.mapping_session.name if entry.mapping_session is not None else None


def claim_submission(
    db: Session,
    submission_id: int,
    *,
    worker_id: str,
    now: datetime | None = None,
    settings: Settings | None = None,
) -> ScoreOutcome | None:
    """Claim the submission for `worker_id` (`lifecycle.claim`); None when claimed (or already held
    by this worker), otherwise the outcome that explains why there is nothing to do. On SQLite,
    takes the write lock first when handed a fresh session."""
    if not db.in_transaction():
        lock_for_write(db)
    return lifecycle.claim(
        db, submission_id, worker_id=worker_id, now=now or utcnow(), settings=settings or get_settings()
    )


def is_monocular(setting: str) -> bool:
    """Whether a method's declared setting is scale-free (mono camera only, no IMU/wheel/depth)."""
    return setting.strip().lower() in MONOCULAR_SETTINGS


# ---- 2. compute --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Parsed:
    session: SessionInputs
    member: str
    trajectory: Trajectory
    query_t_ns: IntArray | None  # place recognition: the session's query frames


def _parse_all(inputs: ScoringInputs) -> list[_Parsed]:
    """Every session file parsed, in track order; raises InvalidTrajectoryFile for the first bad one."""
    names = [s.name for s in inputs.sessions]
    files = {
        f.session: f
        for f in archive.session_files(inputs.archive_bytes, inputs.archive_filename, names, inputs.limits)
    }
    # A place recognizer that localized no frame of a session answers with an empty file (N_p = 0).
    allow_empty = inputs.kind is TrackKind.PLACE_RECOGNITION
    parsed = []
    for session in inputs.sessions:
        file = files[session.name]
        try:
            text = file.content.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InvalidTrajectoryFile(file.member, f"not UTF-8 text (byte {exc.start})") from None
        times = session.image_t_ns if inputs.format is TrajectoryFormat.KITTI else None
        trajectory = parse_trajectory(
            text, inputs.format, source=file.member, times_ns=times, allow_empty=allow_empty
        )
        queries = None
        if allow_empty:
            assert session.image_t_ns is not None  # loaded for every place-recognition session
            queries = select_query_frames(session.image_t_ns, inputs.spec.place_recognition.query_rate_hz)
            _check_answers_query_frames(trajectory, queries, text, file.member)
        parsed.append(_Parsed(session, file.member, trajectory, queries))
    return parsed


QUERY_FRAME_TOLERANCE_NS = 1_000_000
"""A localization answers the query frame stamped within 1 ms of it (TUM files written to the µs)."""


def _check_answers_query_frames(
    localizations: Trajectory, query_t_ns: IntArray, text: str, member: str
) -> None:
    """Place-recognition track rule: every localization answers one query frame of its session (the
    1 Hz image frames of `select_query_frames`, the ones absolute recall counts), at most once.

    Without it the paper's counts can be gamed: §4.8 gives localizations outside the reference's time
    range weight 0, so padding a file with them raises N_tp/L without bound, and so does submitting
    an odometry stream at the camera rate. Raises InvalidTrajectoryFile naming the file and line.
    """
    t = localizations.t_ns
    if t.shape[0] == 0:
        return
    if query_t_ns.shape[0] == 0:
        raise InvalidTrajectoryFile(member, "this session has no query frame: the file must be empty")
    right = np.clip(np.searchsorted(query_t_ns, t), 0, query_t_ns.shape[0] - 1)
    left = np.maximum(right - 1, 0)
    nearest = np.where(np.abs(query_t_ns[left] - t) <= np.abs(query_t_ns[right] - t), left, right)
    off = np.abs(query_t_ns[nearest] - t) > QUERY_FRAME_TOLERANCE_NS
    repeated = np.zeros_like(off)  # a second answer to a frame that an earlier pose answered
    repeated[1:] = (nearest[1:] == nearest[:-1]) & ~off[1:] & ~off[:-1]
    bad = np.flatnonzero(off | repeated)
    if bad.size == 0:
        return
    k = int(bad[0])
    stamp = f"{t[k] // NS_PER_S}.{t[k] % NS_PER_S:09d} s"
    problem = (
        f"localization at {stamp} answers the same query frame as the one before it"
        if not off[k]
        else f"localization at {stamp} is not a query frame of this session"
    )
    raise InvalidTrajectoryFile(
        member,
        f"{problem}: a place-recognition file holds at most one localization per query frame, the "
        f"session's image timestamps taken at 1 Hz (for each whole second from the first image, the "
        f"nearest image; {query_t_ns.shape[0]} query frames here), stamped within 1 ms",
        _data_line_number(text, k),
    )


def _session_result(
    submission_id: int,
    session_id: int,
    gt_version_id: int,
    *,
    error: str | None = None,
    metrics: dict[str, Any] | None = None,
    series_file_id: int | None = None,
) -> SessionResult:
    """One session's row for the current scorer version: its metrics, or the reason it failed."""
    return SessionResult(
        submission_id=submission_id,
        session_id=session_id,
        gt_version_id=gt_version_id,
        scorer_version=SCORER_VERSION,
        ok=error is None,
        error=error,
        metrics=metrics or {},
        series_file_id=series_file_id,
        created_at=utcnow(),
    )


def _public_reason(exc: ScoringError, estimate: Trajectory, spec: Any) -> str:
    """Why a session could not be scored, in words that reveal nothing hidden.

    The scorer's own association message names the reference's time span, which on the server is
    the hidden ground truth's (for imported recordings it may cover only part of the session): the
    submitter is told about their own file and the track's window instead.
    """
    if isinstance(exc, AssociationError) and len(estimate) > 0:
        t = estimate.t_ns
        return (
            f"no pose within {spec.max_diff_s:g} s of a ground-truth pose (the file's poses span "
            f"{t[0] / NS_PER_S:.3f}..{t[-1] / NS_PER_S:.3f} s; check the time unit and the "
            "session's image_timestamps.txt)"
        )
    return _WS.sub(" ", str(exc))


def _data_line_number(text: str, row: int) -> int | None:
    """1-based file line of data row `row` (blank lines, `#` comments and a CSV header skipped)."""
    seen = -1
    for number, raw in enumerate(text.split("\n"), start=1):
        content = raw.split("#", 1)[0].strip()
        if not content or (seen == -1 and content[:1].isalpha()):
            continue
        seen += 1
        if seen == row:
            return number
    return None


def _flat_trajectory_metrics(
    pooled: dict[str, Any], evals: list[TrajectoryEvaluation], spec: Any
) -> dict[str, Any]:
    """The stored aggregate of an odometry or mapping entry (its fields: `app.benchmarks.metrics`)."""
    rmse = np.array([e.ate_trans.rmse for e in evals])
    thresholds = [float(t) for t in spec.ate_thresholds_m]
    fractions = [float(np.mean(rmse < t)) for t in thresholds]
    # Area under the fraction-vs-threshold step curve, normalised to [0, 1] (ETH3D-style).
    robustness = metric_registry.robustness(thresholds, fractions, float(np.mean(fractions)))
    return metric_registry.flatten_trajectory(pooled, robustness)


def _flat_placerec_metrics(paper: dict[str, Any], strict: dict[str, Any]) -> dict[str, Any]:
    """The stored aggregate of a place-recognition entry from both modes' pooled results."""
    return metric_registry.flatten_place_recognition(paper, strict)


@dataclass(frozen=True)
class _SessionScore:
    """One session's outcome, computed without the database: JSON-safe `metrics`, or the public
    `error` that made it fail; the blob to store with it (a trajectory's error series, or a place
    recognizer's Fig. 4 data as JSON bytes)."""

    session_id: int
    name: str
    metrics: dict[str, Any] | None = None
    error: str | None = None
    series: dict[str, NDArray[Any]] | None = None
    figure_json: bytes | None = None
    plots: SessionPlots | None = field(default=None, repr=False)  # what its figures are drawn from


def _failed_session(inputs: ScoringInputs, item: _Parsed, exc: ScoringError) -> _SessionScore:
    reason = f"{item.member}: {_public_reason(exc, item.trajectory, inputs.spec)}"
    return _SessionScore(item.session.session_id, item.session.name, error=reason)


def _series_arrays(evaluation: TrajectoryEvaluation) -> dict[str, NDArray[Any]]:
    """Error series of one session (no ground-truth positions: the blob never leaves the server
    anyway, but pages may render it for any session)."""
    s = evaluation.series
    return {
        "t_ns": s.t_ns,
        "est_positions": s.est_positions,
        "ate_trans_m": s.ate_trans_m,
        "ate_rot_deg": s.ate_rot_deg,
        "distance_m": s.distance_m,
        "segment_length_m": evaluation.drift.segment_length_m,
        "segment_t_err": evaluation.drift.segment_t_err,
        "segment_r_err": evaluation.drift.segment_r_err,
    }


def _store_blob(db: Session, submission_id: int, score: _SessionScore) -> int | None:
    """Store the session's series blob (write step); its file id, or None when it has none."""
    stem = f"{submission_id}-{score.name.replace('/', '__')}"
    if score.series is not None:
        return storage.store_arrays(db, score.series, kind="series", filename=f"{stem}.npz").id
    if score.figure_json is not None:
        stored = storage.store_bytes(
            db, score.figure_json, kind="series", filename=f"{stem}-fig4.json", media_type="application/json"
        )
        return stored.id
    return None


def _plot_inputs(
    build: Callable[..., SessionPlots], result: Any, name: str, shown: bool
) -> SessionPlots | None:
    """The figure inputs the ground-truth policy allows for this session (`app.plots.inputs`: a
    hidden session's positions are dropped there), or None if they cannot be built: figures are
    never worth a score."""
    try:
        return build(result, title=name, shows_groundtruth=shown)
    except Exception:
        log.exception("figure inputs of %s could not be built; no figures for it", name)
        return None


def _rank_value(metrics: dict[str, Any], rank_by: str) -> float | None:
    value = metric_registry.stored_value(metrics, rank_by)
    return float(value) if isinstance(value, int | float) and np.isfinite(value) else None


_WS = re.compile(r"\s+")


def _score_trajectories(
    inputs: ScoringInputs, parsed: list[_Parsed]
) -> tuple[list[_SessionScore], dict[str, Any]]:
    """The odometry and mapping scorer: each session against its ground truth, then pooled."""
    options = inputs.spec.evaluation_options(monocular=inputs.monocular)
    scores: list[_SessionScore] = []
    evaluations: list[TrajectoryEvaluation] = []
    for item in parsed:
        assert item.session.groundtruth is not None  # loaded for every trajectory track
        try:
            evaluation = evaluate_trajectory(item.session.groundtruth, item.trajectory, options)
        except InvalidTrajectoryFile:
            raise
        except ScoringError as exc:
            scores.append(_failed_session(inputs, item, exc))
            continue
        scores.append(
            _SessionScore(
                item.session.session_id,
                item.session.name,
                metrics=_json_safe(evaluation.to_dict()),
                series=_series_arrays(evaluation),
                plots=_plot_inputs(
                    trajectory_plots, evaluation, item.session.name, item.session.shows_groundtruth
                ),
            )
        )
        evaluations.append(evaluation)
    if not evaluations:
        return scores, {}
    return scores, _flat_trajectory_metrics(pool_evaluations(evaluations), evaluations, inputs.spec)


def _score_place_recognition(
    inputs: ScoringInputs, parsed: list[_Parsed]
) -> tuple[list[_SessionScore], dict[str, Any]]:
    """The place-recognition scorer: each session in the track's mode and in the other one (paper
    and strict), against the ground truth or the recorded odometry, then pooled per mode."""
    params = inputs.spec.place_recognition
    options = inputs.spec.placerec_options()
    on_groundtruth = params.reference == "groundtruth"
    other_mode = PlaceRecMode.STRICT if options.mode is PlaceRecMode.PAPER else PlaceRecMode.PAPER
    other_options = replace(options, mode=other_mode)
    scores: list[_SessionScore] = []
    results: list[PlaceRecResult] = []
    others: list[PlaceRecResult] = []
    for item in parsed:
        session = item.session
        if on_groundtruth:
            assert session.groundtruth is not None
            reference = session.groundtruth
        else:
            assert session.odometry is not None
            reference = odometry_reference(session.odometry)
        try:
            result = evaluate_place_recognition(
                reference,
                item.trajectory,
                options,
                query_t_ns=item.query_t_ns,
                reference_is_ground_truth=on_groundtruth,
            )
            # Absolute recall does not depend on the mode: computed once (above) and shared.
            other = replace(
                evaluate_place_recognition(
                    reference,
                    item.trajectory,
                    other_options,
                    query_t_ns=item.query_t_ns,
                    reference_is_ground_truth=False,
                ),
                recall=result.recall,
            )
        except InvalidTrajectoryFile:
            raise
        except ScoringError as exc:
            scores.append(_failed_session(inputs, item, exc))
            continue
        metrics = result.to_dict()
        metrics[f"{other_mode.value}_mode"] = {
            k: v for k, v in other.to_dict().items() if k not in ("weights", "recall")
        }
        if session.mapping_session is not None:
            metrics["mapping_session"] = session.mapping_session
        scores.append(
            _SessionScore(
                session.session_id,
                session.name,
                metrics=_json_safe(metrics),
                figure_json=json.dumps(result.figure.to_dict(), allow_nan=False).encode("utf-8"),
                plots=_plot_inputs(placerec_plots, result, session.name, session.shows_groundtruth),
            )
        )
        results.append(result)
        others.append(other)
    if not results:
        return scores, {}
    return scores, _flat_placerec_metrics(pool_place_recognition(results), pool_place_recognition(others))


_Scorer = Callable[[ScoringInputs, list[_Parsed]], tuple[list[_SessionScore], dict[str, Any]]]
_SCORERS: dict[TrackKind, _Scorer] = {
    TrackKind.ODOMETRY: _score_trajectories,
    TrackKind.MAPPING: _score_trajectories,
    TrackKind.PLACE_RECOGNITION: _score_place_recognition,
}


@dataclass(frozen=True)
class ComputedScores:
    """What the compute step found: a rejection (`rejected`: the file/line message), or the
    sessions' outcomes with the pooled, JSON-safe `aggregate` and its ranking value."""

    rejected: str | None = None
    # A file the scorer refused while scoring (not while parsing) also removes a result set of the
    # same versions that an earlier run left, as a bad file found at parse time never had one.
    drop_previous: bool = False
    sessions: tuple[_SessionScore, ...] = ()
    aggregate: dict[str, Any] = field(default_factory=dict)
    rank_value: float | None = None


def compute_scores(inputs: ScoringInputs) -> ComputedScores:
    """Parse and score every session (no database access: run it outside any transaction)."""
    try:
        parsed = _parse_all(inputs)
    except (InvalidTrajectoryFile, archive.InvalidArchive) as exc:
        return ComputedScores(rejected=str(exc))
    try:
        sessions, aggregate = _SCORERS[inputs.kind](inputs, parsed)
    except InvalidTrajectoryFile as exc:
        return ComputedScores(rejected=str(exc), drop_previous=True)
    aggregate = _json_safe(aggregate)
    return ComputedScores(
        sessions=tuple(sessions), aggregate=aggregate, rank_value=_rank_value(aggregate, inputs.spec.rank_by)
    )


# ---- 3. write ----------------------------------------------------------------------------------


def write_scores(db: Session, inputs: ScoringInputs, computed: ComputedScores) -> ScoreOutcome:
    """Store the computed scores if this worker still holds the lease (else write nothing)."""
    submission_id = inputs.submission_id
    submission = lifecycle.held_lease(db, submission_id, inputs.worker_id)
    repo = SubmissionRepository(db)
    if submission is None:
        current = repo.get(submission_id)
        status = current.status if current is not None else None
        log.warning(
            "submission %s: lease of %s lost (now %s); results dropped",
            submission_id,
            inputs.worker_id,
            status,
        )
        return ScoreOutcome(
            submission_id,
            status,
            "lease-lost",
            f"no longer held by {inputs.worker_id}; nothing written",
            gt_version=inputs.gt_version,
        )
    if computed.rejected is not None:
        if computed.drop_previous:
            repo.delete_results(submission_id, inputs.gt_version_id, SCORER_VERSION)
            standings.refresh_submission(db, submission)  # ranked on its older results, if any
        lifecycle.reject(db, submission, computed.rejected, utcnow())
        return ScoreOutcome(
            submission_id, submission.status, "rejected", computed.rejected, gt_version=inputs.gt_version
        )
    repo.delete_results(submission_id, inputs.gt_version_id, SCORER_VERSION)
    for score in computed.sessions:
        db.add(
            _session_result(
                submission_id,
                score.session_id,
                inputs.gt_version_id,
                error=score.error,
                metrics=score.metrics,
                series_file_id=_store_blob(db, submission_id, score),
            )
        )
    failures = [s.error for s in computed.sessions if s.error is not None]
    n_sessions = len(computed.sessions)
    db.add(
        AggregateResult(
            submission_id=submission_id,
            gt_version_id=inputs.gt_version_id,
            scorer_version=SCORER_VERSION,
            complete=not failures,
            n_sessions=n_sessions,
            n_failed=len(failures),
            rank_value=computed.rank_value,
            metrics=computed.aggregate,
            created_at=utcnow(),
        )
    )
    note = (
        f"{len(failures)} of {n_sessions} sessions could not be scored: " + "; ".join(failures[:5])
        if failures
        else None
    )
    lifecycle.mark_scored(db, submission, note, utcnow())
    # The leaderboard's read model, in the transaction that writes the results (DESIGN §2).
    standings.refresh_submission(db, submission)
    return ScoreOutcome(
        submission_id,
        submission.status,
        "scored",
        submission.error,
        gt_version=inputs.gt_version,
        sessions=n_sessions,
        failed_sessions=len(failures),
    )


# ---- entry points ------------------------------------------------------------------------------


def score_claimed(
    database: Database, submission_id: int, *, worker_id: str, settings: Settings
) -> ScoreOutcome:
    """The worker's run after its committed claim: read, compute and write, each step in its own
    short transaction (module docstring); the write lock is taken only for the final write."""
    with database.session() as db:
        inputs = load_inputs(db, submission_id, worker_id=worker_id, settings=settings)
    computed = compute_scores(inputs)
    with database.session() as db:
        lock_for_write(db)
        outcome = write_scores(db, inputs, computed)
    if outcome.action == "scored":
        drawn = draw_figures(computed)  # after the scores are committed: they never wait for it
        try:
            with database.session() as db:
                lock_for_write(db)
                _store_drawn(db, inputs, drawn)
        except Exception:  # the scores are stored; figures are not worth a retry
            log.exception("submission %s: figures could not be stored", submission_id)
    return outcome


def score_submission(
    db: Session,
    submission_id: int,
    *,
    worker_id: str,
    now: datetime | None = None,
    settings: Settings | None = None,
    figures: bool = True,
) -> ScoreOutcome:
    """Claim, validate, score and store one submission in the caller's session, then (`figures`)
    draw and store its figures in a savepoint. Never commits."""
    settings = settings or get_settings()
    not_claimed = claim_submission(db, submission_id, worker_id=worker_id, now=now, settings=settings)
    if not_claimed is not None:
        return not_claimed
    inputs = load_inputs(db, submission_id, worker_id=worker_id, settings=settings)
    computed = compute_scores(inputs)
    outcome = write_scores(db, inputs, computed)
    if outcome.action == "scored" and figures:
        drawn = draw_figures(computed)
        try:
            with db.begin_nested():  # a failure here rolls back the figures only
                _store_drawn(db, inputs, drawn)
        except Exception:
            log.exception("submission %s: figures could not be stored", submission_id)
    return outcome


def draw_figures(computed: ComputedScores) -> dict[int, list[RenderedFigure]]:
    """Each scored session's figures as PNG (session id -> figures), drawn from the inputs the
    ground-truth policy allowed; no database. A figure that fails is logged and left out."""
    drawn: dict[int, list[RenderedFigure]] = {}
    started = time.perf_counter()
    for score in computed.sessions:
        if score.plots is None:
            continue
        try:
            drawn[score.session_id] = draw_session(score.plots)
        except Exception:  # e.g. matplotlib missing: scores stand without figures
            log.exception("figures of %s could not be drawn", score.name)
    log.debug("drew %d figures in %.3f s", sum(map(len, drawn.values())), time.perf_counter() - started)
    return drawn


def _store_drawn(db: Session, inputs: ScoringInputs, drawn: dict[int, list[RenderedFigure]]) -> None:
    result_figures.store_figures(db, inputs.submission_id, inputs.gt_version_id, SCORER_VERSION, drawn)
