"""Scoring one submission against the hidden ground truth: the worker's entry point.

`score_submission(db, submission_id, worker_id=...)` is what the `scoring.score_submission` task
calls inside its session scope (the caller commits; this module never does). It:

1. locks the submission row and checks its state: a missing, cancelled, withdrawn, rejected,
   failed or scored submission, or one running under another worker's live lease, is left alone
   (`action` says why); re-scoring goes through `service.request_rescore`, which re-queues;
2. claims it (`running`, `worker_id`, `lease_expires_at = now + LEASE_S`, `attempts += 1`), or
   marks it `failed` when it was already claimed `max_attempts` times;
3. reads the stored archive, the track's sessions and, per session, the hidden ground truth of the
   current version from the database;
4. parses every file first: one bad file → `rejected` with the scorer's file/line message and no
   results (deterministic: the task must not retry);
5. scores each session (`evaluate_trajectory` with the track's `EvaluationOptions` — the track's
   `monocular_alignment` (Sim(3)) on a mapping track for a method declared `monocular`, or whose
   setting is plain `mono` — or `evaluate_place_recognition` for the
   place-recognition track, in paper mode and in strict mode); a session the scorer cannot score
   (no match, degenerate alignment) is stored as failed and makes the entry incomplete;
6. stores per-session rows (with error series blobs) and one aggregate row keyed by (submission,
   gt_version, scorer_version) — a re-run for the same versions replaces that set, so there is
   always exactly one; other versions' rows stay as history — and marks the submission `scored`.

Infrastructure errors (database, storage) propagate so that the task can retry. On SQLite the
function takes the write lock first when handed a fresh session, so the claim cannot fail on a lock
upgrade. `claim_submission` is the claim step alone, for a worker that wants to commit the claim
(making its lease visible to the sweeper) before the long scoring transaction.
"""

from __future__ import annotations

import json
import logging
import re
from dataclasses import dataclass, replace
from datetime import datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from app.benchmarks import metrics as metric_registry
from app.benchmarks import service as benchmarks
from app.benchmarks.repository import BenchmarkRepository
from app.benchmarks.spec import TrackKind
from app.core import storage
from app.core.db import lock_for_write
from app.core.settings import Settings, get_settings
from app.models import (
    AggregateResult,
    BenchmarkSession,
    GroundTruthVersion,
    RuleEvent,
    SessionResult,
    Submission,
    SubmissionStatus,
    TrackSession,
    utcnow,
)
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
from app.submissions import archive, standings
from app.submissions.repository import SubmissionRepository

log = logging.getLogger(__name__)

MONOCULAR_SETTINGS = frozenset({"mono", "monocular", "scale-free", "mono-scale-free"})


@dataclass(frozen=True)
class ScoreOutcome:
    """What one call did. `action`: scored | rejected | failed | already-scored | busy | skipped | missing."""

    submission_id: int
    status: str | None
    action: str
    error: str | None = None
    gt_version: int | None = None
    scorer_version: str = SCORER_VERSION
    sessions: int = 0
    failed_sessions: int = 0


def _current_version(db: Session, submission: Submission) -> GroundTruthVersion:
    version = BenchmarkRepository(db).current_gt_version(submission.track.benchmark_id)
    if version is None:
        raise LookupError(f"benchmark of submission {submission.id} has no ground-truth version")
    return version


def _lease(settings: Settings, now: datetime) -> datetime:
    return now + timedelta(seconds=settings.lease_s)


def claim_submission(
    db: Session,
    submission_id: int,
    *,
    worker_id: str,
    now: datetime | None = None,
    settings: Settings | None = None,
) -> ScoreOutcome | None:
    """Claim the submission for `worker_id`; None when claimed (or already held by this worker),
    otherwise the outcome that explains why there is nothing to do."""
    settings = settings or get_settings()
    now = now or utcnow()
    if not db.in_transaction():
        lock_for_write(db)
    submission = SubmissionRepository(db).get_for_update(submission_id)
    if submission is None:
        return ScoreOutcome(submission_id, None, "missing", f"no submission {submission_id}")
    status = submission.status
    if status in (
        SubmissionStatus.CANCELLED,
        SubmissionStatus.WITHDRAWN,
        SubmissionStatus.REJECTED,
        SubmissionStatus.FAILED,
    ):
        return ScoreOutcome(submission_id, status, "skipped", submission.error)
    if status == SubmissionStatus.SCORED:
        # Scored entries are re-scored only through `request_rescore`, which puts them back in
        # `queued`; a late duplicate message must not re-run (or fail) a finished submission.
        version = _current_version(db, submission)
        current = SubmissionRepository(db).aggregate(submission.id, version.id, SCORER_VERSION)
        note = None if current is not None else "results are for an older version; request a rescore"
        return ScoreOutcome(submission_id, status, "already-scored", note, gt_version=version.number)
    if status == SubmissionStatus.RUNNING:
        if submission.worker_id == worker_id:
            submission.lease_expires_at = _lease(settings, now)
            return None
        if submission.lease_expires_at is not None and submission.lease_expires_at > now:
            return ScoreOutcome(submission_id, status, "busy", f"running on {submission.worker_id}")
    if submission.attempts >= settings.max_attempts:
        submission.status = SubmissionStatus.FAILED.value
        submission.error = f"scoring was attempted {submission.attempts} times without finishing"
        submission.finished_at = now
        submission.lease_expires_at = None
        _event(db, submission, "failed", submission.error, now)
        return ScoreOutcome(submission_id, submission.status, "failed", submission.error)
    submission.status = SubmissionStatus.RUNNING.value
    submission.worker_id = worker_id
    submission.attempts += 1
    submission.started_at = now
    submission.lease_expires_at = _lease(settings, now)
    db.flush()
    return None


def _event(db: Session, submission: Submission, kind: str, detail: str, now: datetime) -> None:
    SubmissionRepository(db).add_event(
        RuleEvent(
            user_id=submission.user_id,
            track_id=submission.track_id,
            submission_id=submission.id,
            kind=kind,
            detail=detail,
            created_at=now,
        )
    )


def is_monocular(setting: str) -> bool:
    """Whether a method's declared setting is scale-free (mono camera only, no IMU/wheel/depth)."""
    return setting.strip().lower() in MONOCULAR_SETTINGS


@dataclass(frozen=True)
class _Parsed:
    entry: TrackSession
    member: str
    trajectory: Trajectory


def _parse_all(
    db: Session, submission: Submission, entries: list[TrackSession], limits: archive.ArchiveLimits
) -> list[_Parsed]:
    """Every session file parsed, in track order; raises InvalidTrajectoryFile for the first bad one."""
    data = storage.read_bytes(db, submission.archive_file_id)
    names = [e.session.name for e in entries]
    files = {f.session: f for f in archive.session_files(data, submission.archive_filename, names, limits)}
    fmt = TrajectoryFormat(submission.format)
    # A place recognizer that localized no frame of a session answers with an empty file (N_p = 0).
    allow_empty = TrackKind(submission.track.kind) is TrackKind.PLACE_RECOGNITION
    parsed = []
    for entry in entries:
        file = files[entry.session.name]
        try:
            text = file.content.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InvalidTrajectoryFile(file.member, f"not UTF-8 text (byte {exc.start})") from None
        times = benchmarks.load_image_timestamps(db, entry.session) if fmt is TrajectoryFormat.KITTI else None
        trajectory = parse_trajectory(text, fmt, source=file.member, times_ns=times, allow_empty=allow_empty)
        if allow_empty:
            rate_hz = benchmarks.track_spec(submission.track).place_recognition.query_rate_hz
            queries = select_query_frames(benchmarks.load_image_timestamps(db, entry.session), rate_hz)
            _check_answers_query_frames(trajectory, queries, text, file.member)
        parsed.append(_Parsed(entry, file.member, trajectory))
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
    submission: Submission,
    session_id: int,
    gt_version_id: int,
    *,
    error: str | None = None,
    metrics: dict[str, Any] | None = None,
    series_file_id: int | None = None,
) -> SessionResult:
    """One session's row for the current scorer version: its metrics, or the reason it failed."""
    return SessionResult(
        submission_id=submission.id,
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


def _series_blob(db: Session, submission: Submission, session: BenchmarkSession, evaluation: Any) -> int:
    """Error series of one session (no ground-truth positions: the blob never leaves the server
    anyway, but pages may render it for any session)."""
    s = evaluation.series
    stored = storage.store_arrays(
        db,
        {
            "t_ns": s.t_ns,
            "est_positions": s.est_positions,
            "ate_trans_m": s.ate_trans_m,
            "ate_rot_deg": s.ate_rot_deg,
            "distance_m": s.distance_m,
            "segment_length_m": evaluation.drift.segment_length_m,
            "segment_t_err": evaluation.drift.segment_t_err,
            "segment_r_err": evaluation.drift.segment_r_err,
        },
        kind="series",
        filename=f"{submission.id}-{session.name.replace('/', '__')}.npz",
    )
    return stored.id


def _placerec_blob(
    db: Session, submission: Submission, session: BenchmarkSession, result: PlaceRecResult
) -> int:
    content = json.dumps(result.figure.to_dict(), allow_nan=False).encode("utf-8")
    stored = storage.store_bytes(
        db,
        content,
        kind="series",
        filename=f"{submission.id}-{session.name.replace('/', '__')}-fig4.json",
        media_type="application/json",
    )
    return stored.id


def _rank_value(metrics: dict[str, Any], rank_by: str) -> float | None:
    value = metric_registry.stored_value(metrics, rank_by)
    return float(value) if isinstance(value, int | float) and np.isfinite(value) else None


_WS = re.compile(r"\s+")


def score_submission(
    db: Session,
    submission_id: int,
    *,
    worker_id: str,
    now: datetime | None = None,
    settings: Settings | None = None,
) -> ScoreOutcome:
    """Claim, validate, score and store one submission (module docstring). Never commits."""
    settings = settings or get_settings()
    now = now or utcnow()
    not_claimed = claim_submission(db, submission_id, worker_id=worker_id, now=now, settings=settings)
    if not_claimed is not None:
        return not_claimed
    repo = SubmissionRepository(db)
    submission = repo.get(submission_id)
    assert submission is not None
    track = submission.track
    spec = benchmarks.track_spec(track)
    version = _current_version(db, submission)
    entries = list(BenchmarkRepository(db).track_entries(track.id))
    _, limits = archive.archive_limits(settings, track)
    try:
        parsed = _parse_all(db, submission, entries, limits)
    except (InvalidTrajectoryFile, archive.InvalidArchive) as exc:
        message = str(exc)
        submission.status = SubmissionStatus.REJECTED.value
        submission.error = message
        submission.finished_at = utcnow()
        submission.lease_expires_at = None
        _event(db, submission, "rejected", message, now)
        return ScoreOutcome(submission_id, submission.status, "rejected", message, gt_version=version.number)

    repo.delete_results(submission.id, version.id, SCORER_VERSION)
    kind = TrackKind(track.kind)
    sessions_ok: list[tuple[_Parsed, Any]] = []
    failures: list[str] = []
    strict_results: list[PlaceRecResult] = []
    for item in parsed:
        session = item.entry.session
        gt = benchmarks.load_groundtruth(db, version.id, session.id)
        series_id: int | None = None
        try:
            if kind is TrackKind.PLACE_RECOGNITION:
                params = spec.place_recognition
                options = spec.placerec_options()
                reference = (
                    gt
                    if params.reference == "groundtruth"
                    else odometry_reference(benchmarks.load_odometry(db, session))
                )
                queries = select_query_frames(
                    benchmarks.load_image_timestamps(db, session), params.query_rate_hz
                )
                paper = evaluate_place_recognition(
                    reference,
                    item.trajectory,
                    options,
                    query_t_ns=queries,
                    reference_is_ground_truth=params.reference == "groundtruth",
                )
                strict_mode = (
                    PlaceRecMode.STRICT if options.mode is PlaceRecMode.PAPER else PlaceRecMode.PAPER
                )
                other = evaluate_place_recognition(
                    reference,
                    item.trajectory,
                    replace(options, mode=strict_mode),
                    query_t_ns=queries,
                    reference_is_ground_truth=params.reference == "groundtruth",
                )
                result: Any = paper
                metrics = paper.to_dict()
                metrics[f"{strict_mode.value}_mode"] = {
                    k: v for k, v in other.to_dict().items() if k not in ("weights", "recall")
                }
                if item.entry.mapping_session is not None:
                    metrics["mapping_session"] = item.entry.mapping_session.name
                strict_results.append(other)
                series_id = _placerec_blob(db, submission, session, paper)
            else:
                method = submission.method
                monocular = kind is TrackKind.MAPPING and (method.monocular or is_monocular(method.setting))
                evaluation = evaluate_trajectory(
                    gt, item.trajectory, spec.evaluation_options(monocular=monocular)
                )
                result = evaluation
                metrics = evaluation.to_dict()
                series_id = _series_blob(db, submission, session, evaluation)
        except InvalidTrajectoryFile as exc:
            message = str(exc)
            submission.status = SubmissionStatus.REJECTED.value
            submission.error = message
            submission.finished_at = utcnow()
            submission.lease_expires_at = None
            repo.delete_results(submission.id, version.id, SCORER_VERSION)
            _event(db, submission, "rejected", message, now)
            standings.refresh_submission(db, submission)
            return ScoreOutcome(
                submission_id, submission.status, "rejected", message, gt_version=version.number
            )
        except ScoringError as exc:
            reason = f"{item.member}: {_public_reason(exc, item.trajectory, spec)}"
            failures.append(reason)
            db.add(_session_result(submission, session.id, version.id, error=reason))
            continue
        db.add(
            _session_result(
                submission, session.id, version.id, metrics=_json_safe(metrics), series_file_id=series_id
            )
        )
        sessions_ok.append((item, result))

    aggregate_metrics: dict[str, Any] = {}
    if sessions_ok:
        if kind is TrackKind.PLACE_RECOGNITION:
            papers = [r for _, r in sessions_ok]
            aggregate_metrics = _flat_placerec_metrics(
                pool_place_recognition(papers), pool_place_recognition(strict_results)
            )
        else:
            evals = [r for _, r in sessions_ok]
            aggregate_metrics = _flat_trajectory_metrics(pool_evaluations(evals), evals, spec)
    aggregate_metrics = _json_safe(aggregate_metrics)
    complete = not failures
    db.add(
        AggregateResult(
            submission_id=submission.id,
            gt_version_id=version.id,
            scorer_version=SCORER_VERSION,
            complete=complete,
            n_sessions=len(parsed),
            n_failed=len(failures),
            rank_value=_rank_value(aggregate_metrics, spec.rank_by),
            metrics=aggregate_metrics,
            created_at=utcnow(),
        )
    )
    submission.status = SubmissionStatus.SCORED.value
    submission.error = (
        None
        if complete
        else f"{len(failures)} of {len(parsed)} sessions could not be scored: " + "; ".join(failures[:5])
    )
    submission.finished_at = utcnow()
    submission.lease_expires_at = None
    db.flush()
    standings.refresh_submission(db, submission)
    return ScoreOutcome(
        submission_id,
        submission.status,
        "scored",
        submission.error,
        gt_version=version.number,
        sessions=len(parsed),
        failed_sessions=len(failures),
    )
