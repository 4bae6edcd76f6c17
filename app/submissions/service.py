"""Submission lifecycle: upload, visibility, publish/withdraw, sweeping and re-scoring.

Services flush, never commit; tasks go into the caller's `TaskBuffer` and are published after the
commit. Visibility: the owner and admins see everything of a submission; others see it only when it
is published, not hidden and not expired, and never learn the owner of an anonymous entry.
"""

from __future__ import annotations

import io
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any, BinaryIO

from sqlalchemy.orm import Session

from app.benchmarks.exceptions import NoBenchmark
from app.benchmarks.repository import BenchmarkRepository
from app.benchmarks.service import current_benchmark, get_track, track_rules, track_session_names
from app.core import storage
from app.core.queue import TaskBuffer
from app.core.settings import Settings
from app.models import (
    RANKED_STATUSES,
    RESCORE_STATUSES,
    Method,
    RuleEventKind,
    StoredFile,
    Submission,
    SubmissionStatus,
    User,
    utcnow,
)
from app.scoring import SCORER_VERSION
from app.scoring.formats import TrajectoryFormat
from app.submissions import archive, lifecycle, standings
from app.submissions.archive import archive_limits
from app.submissions.exceptions import (
    InvalidArchive,
    InvalidSubmission,
    InvalidTransition,
    NotOwner,
    SubmissionNotFound,
    UploadTooLarge,
)
from app.submissions.quota import (
    QuotaStatus,
    check_and_reserve,
    quota_status,
    record_refused_upload,
)
from app.submissions.repository import MethodRepository, SubmissionRepository
from app.submissions.schemas import SubmissionCreate

log = logging.getLogger(__name__)


def _method_for(db: Session, user: User, form: SubmissionCreate) -> Method:
    methods = MethodRepository(db)
    method = methods.by_name(user.id, form.method_name.strip())
    if method is None:
        method = methods.add(Method(user_id=user.id, name=form.method_name.strip(), created_at=utcnow()))
    for field in ("setting", "hardware", "paper_url", "code_url", "description"):
        value = getattr(form, field)
        if value:
            setattr(method, field, value)
    if form.runtime_s is not None:
        method.runtime_s = form.runtime_s
    if form.monocular is not None:
        method.monocular = form.monocular
    return method


def _rewound(upload: BinaryIO, stored: StoredFile) -> BinaryIO:
    """The upload from its start, to check it as a stream (a spooled file: on disk when large);
    the stored copy, uncompressed, only when the upload cannot seek."""
    if upload.seekable():
        upload.seek(0)
        return upload
    return io.BytesIO(storage.decode(stored))


@dataclass(frozen=True)
class CreatedSubmission:
    submission: Submission
    quota: QuotaStatus


def create_submission(
    db: Session,
    tasks: TaskBuffer,
    settings: Settings,
    user: User,
    form: SubmissionCreate,
    upload: BinaryIO,
    filename: str,
    *,
    now: datetime | None = None,
    is_baseline: bool = False,
) -> CreatedSubmission:
    """Accept an upload: quota under lock, stream to storage, archive checks, row `queued`, task buffered.

    An upload refused for its content (413 too large, 422 invalid archive) raises with an
    `upload_refused` rule event in the error's `audit` rows: the request dependency
    (`app.core.deps.get_db`) stores it after the rollback, and it counts against the track's
    rejected quota, so the next upload past that quota gets 429 with Retry-After before it is read.
    Callers outside a request that want the event kept add `error.audit` themselves."""
    now = now or utcnow()
    try:
        fmt = TrajectoryFormat(form.format)
    except ValueError:
        choices = ", ".join(f.value for f in TrajectoryFormat)
        raise InvalidSubmission(f"format {form.format!r} is not one of {choices}") from None
    if not form.method_name.strip():
        raise InvalidSubmission("method_name must not be blank")
    track = get_track(db, form.track)
    repo = SubmissionRepository(db)
    quota = check_and_reserve(repo, user, track, now)
    max_bytes, limits = archive_limits(settings, track)
    safe_name = (filename or "upload").rsplit("/", 1)[-1][:255]
    try:
        stored = storage.store_stream(
            db,
            upload,
            kind="upload",
            filename=safe_name,
            media_type="application/octet-stream",
            max_bytes=max_bytes,
        )
    except storage.StreamTooLarge:
        too_large = UploadTooLarge(f"{safe_name}: larger than the upload limit of {max_bytes} bytes")
        record_refused_upload(too_large, user, track, now)
        raise too_large from None
    sessions = track_session_names(db, track)
    try:
        files = archive.check_upload(_rewound(upload, stored), safe_name, sessions, limits)
    except InvalidArchive as refused:
        # Bad input at upload time counts against the small rejected quota (DESIGN §6) like a file
        # the worker rejects; the rule event is an audit row, stored after the request rolls back.
        record_refused_upload(refused, user, track, now)
        raise
    method = _method_for(db, user, form)
    rules = track_rules(track)
    expiry_days = (
        rules.anonymous_expiry_days
        if "anonymous_expiry_days" in rules.model_fields_set
        else settings.anonymous_expiry_days
    )
    submission = lifecycle.accept(
        db,
        Submission(
            user_id=user.id,
            method_id=method.id,
            track_id=track.id,
            format=fmt.value,
            description=form.description,
            archive_file_id=stored.id,
            archive_filename=safe_name,
            manifest={f.member: f.session for f in files},
            anonymous=form.anonymous,
            is_baseline=is_baseline,
            created_at=now,
            expires_at=now + timedelta(days=expiry_days) if form.anonymous else None,
        ),
        now,
    )
    tasks.score_submission(submission.id)
    return CreatedSubmission(submission=submission, quota=quota)


def quota_for(db: Session, user: User, track_name: str, *, now: datetime | None = None) -> QuotaStatus:
    return quota_status(SubmissionRepository(db), user, get_track(db, track_name), now or utcnow())


# ---- visibility ----------------------------------------------------------------------------------


def is_public(submission: Submission, now: datetime) -> bool:
    expired = submission.expires_at is not None and submission.expires_at <= now
    return submission.published and not submission.hidden and not expired


def can_manage(user: User | None, submission: Submission) -> bool:
    return user is not None and (user.is_admin or user.id == submission.user_id)


def get_visible(
    db: Session, submission_id: int, user: User | None, *, now: datetime | None = None
) -> Submission:
    """The submission if `user` may see it; otherwise the same 404 as for a missing one."""
    submission = SubmissionRepository(db).get(submission_id)
    if submission is None or not (can_manage(user, submission) or is_public(submission, now or utcnow())):
        raise SubmissionNotFound(f"no submission {submission_id}")
    return submission


def get_managed(db: Session, submission_id: int, user: User) -> Submission:
    submission = SubmissionRepository(db).get_for_update(submission_id)
    if submission is None or not can_manage(user, submission):
        raise SubmissionNotFound(f"no submission {submission_id}")
    return submission


def publish(db: Session, submission_id: int, user: User, *, now: datetime | None = None) -> Submission:
    """Make a scored submission public. One being re-scored (queued/running/failed again, with
    results from before) can be published too: the leaderboard ranks it on those results.
    Only the owner publishes: results stay private until the owner decides (an admin may hide or
    unpublish another user's entry, never make it public)."""
    submission = get_managed(db, submission_id, user)
    if submission.user_id != user.id:
        raise NotOwner(f"submission {submission_id} is not yours: only its owner can publish it")
    rescoring = (
        submission.status in RANKED_STATUSES
        and SubmissionRepository(db).latest_aggregate(submission.id) is not None
    )
    if submission.status != SubmissionStatus.SCORED and not rescoring:
        raise InvalidTransition(
            f"submission {submission_id} is {submission.status}; only scored submissions can be published"
        )
    if not submission.published:
        submission.published = True
        submission.published_at = now or utcnow()
    return submission


def unpublish(db: Session, submission_id: int, user: User) -> Submission:
    submission = get_managed(db, submission_id, user)
    submission.published = False
    return submission


def withdraw(db: Session, submission_id: int, user: User, *, now: datetime | None = None) -> Submission:
    """Take a submission back: `cancelled` while waiting or running (a worker finishing later sees the
    state and drops its results), `withdrawn` once finished. Withdrawn entries leave the leaderboard."""
    submission = get_managed(db, submission_id, user)
    lifecycle.withdraw(db, submission, now or utcnow())
    return submission


# ---- sweeper -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepResult:
    resend: list[int]  # queued again or still queued: send their task again (after commit)
    failed: list[int]  # gave up after max attempts


def requeue_lost(
    db: Session, now: datetime | None = None, *, settings: Settings | None = None
) -> SweepResult:
    """Find work whose message or worker was lost (DESIGN §6); the caller commits, then re-sends.

    - `queued`/`received` whose task was last sent more than `queued_resend_s` ago and that no worker
      claimed: re-send (its `last_sent_at` is bumped so that the next sweep waits again).
    - `running` whose lease expired (the worker died or hangs): back to `queued` and re-send; when it
      was already claimed `max_attempts` times, `failed` with the reason (never counted against
      the user's quota).
    Rows are locked with SKIP LOCKED on PostgreSQL, so concurrent sweepers do not double-send.
    """
    from app.core.settings import get_settings

    settings = settings or get_settings()
    now = now or utcnow()
    repo = SubmissionRepository(db)
    resend: list[int] = []
    failed: list[int] = []
    for submission in repo.stale_queued(now - timedelta(seconds=settings.queued_resend_s)):
        submission.last_sent_at = now
        resend.append(submission.id)
    for submission in repo.expired_leases(now):
        expired_at = submission.lease_expires_at
        if submission.attempts >= settings.max_attempts:
            reason = (
                f"scoring did not finish after {submission.attempts} attempts (last worker "
                f"{submission.worker_id or 'unknown'}, lease expired "
                f"{expired_at:%Y-%m-%d %H:%M:%S} UTC); the host has been notified in the logs"
                if expired_at is not None
                else f"scoring did not finish after {submission.attempts} attempts"
            )
            lifecycle.fail(db, submission, reason, now)
            failed.append(submission.id)
            continue
        lifecycle.requeue(db, submission, now)
        resend.append(submission.id)
    db.flush()
    return SweepResult(resend=resend, failed=failed)


# ---- re-scoring ----------------------------------------------------------------------------------


def request_rescore(
    db: Session,
    tasks: TaskBuffer,
    *,
    track: str | None = None,
    submission_id: int | None = None,
    force: bool = False,
    now: datetime | None = None,
) -> list[int]:
    """Queue, for a new ground-truth or scorer version (DESIGN §6), every `scored` or `failed`
    submission (of `track`, or all) that has no results for the current versions (`force`: every
    scored one, and the failed ones). Old results are kept: the leaderboard keeps ranking an entry
    on them until the new ones land, and the upload time (the rank tie-breaker) is not touched.

    Which submissions: `rejected` ones were bad input (the file or archive, not the ground truth or
    scorer, was at fault), `cancelled` and `withdrawn` ones were taken back by their owner, and
    running/queued ones are already on their way: none of them is ever re-queued
    (`submission_id`: just that one, refused with a clear error when a re-score would not take
    it). `failed` ones are (a system fault, DESIGN §6: retried, never the user's loss); they lack
    current results by definition, so every re-score retries them with a fresh attempt budget.

    Re-scoring is the host's action: the `rescore` rule event it writes marks the submission so
    that the quota keeps charging it as it was before (see `app.submissions.quota`)."""
    now = now or utcnow()
    benchmark = current_benchmark(db)
    bench_repo = BenchmarkRepository(db)
    version = bench_repo.current_gt_version(benchmark.id)
    if version is None:
        raise NoBenchmark("the benchmark has no ground truth loaded")
    standings.ensure_current(db)
    tracks = [get_track(db, track)] if track else list(bench_repo.tracks(benchmark.id))
    repo = SubmissionRepository(db)
    if submission_id is not None:
        # One submission (`submission_id`, within `track` when given): the same rules as for many.
        chosen = repo.get(submission_id)
        if chosen is None or chosen.track_id not in {t.id for t in tracks}:
            raise SubmissionNotFound(
                f"no submission {submission_id}" + (f" on track {track!r}" if track else "")
            )
        if chosen.status not in RESCORE_STATUSES:
            allowed = " or ".join(s.value for s in RESCORE_STATUSES)
            raise InvalidTransition(
                f"submission {submission_id} is {chosen.status.value}: "
                f"only {allowed} submissions are re-scored"
            )
        candidates: Sequence[Submission] = [chosen]
    else:
        candidates = repo.of_track_with_status([t.id for t in tracks], RESCORE_STATUSES)
    queued: list[int] = []
    for submission in candidates:
        if not force and repo.aggregate(submission.id, version.id, SCORER_VERSION) is not None:
            continue
        lifecycle.request_rescore(
            db, submission, f"gt version {version.number}, scorer {SCORER_VERSION}", now
        )
        tasks.score_submission(submission.id)
        queued.append(submission.id)
    db.flush()
    return queued


def results_of(db: Session, submission: Submission) -> tuple[Any, list[Any]]:
    """(current aggregate or the latest one, its session results)."""
    repo = SubmissionRepository(db)
    version = BenchmarkRepository(db).current_gt_version(submission.track.benchmark_id)
    aggregate = repo.aggregate(submission.id, version.id, SCORER_VERSION) if version is not None else None
    if aggregate is None:
        aggregate = repo.latest_aggregate(submission.id)
    if aggregate is None:
        return None, []
    rows = repo.session_results(submission.id, aggregate.gt_version_id, aggregate.scorer_version)
    return aggregate, list(rows)


__all__ = [
    "CreatedSubmission",
    "SweepResult",
    "create_submission",
    "get_visible",
    "publish",
    "request_rescore",
    "requeue_lost",
    "unpublish",
    "withdraw",
]


# ---- moderation and status -----------------------------------------------------------------------

MODERATION_FLAGS = ("hidden", "flagged", "verified", "is_baseline")


def moderate(
    db: Session, submission_id: int, admin: User, flags: dict[str, bool], *, now: datetime | None = None
) -> Submission:
    """Set admin flags (hidden, flagged, verified, is_baseline) on a submission; logged as a rule event."""
    from app.accounts.service import require_admin

    require_admin(admin)
    submission = SubmissionRepository(db).get_for_update(submission_id)
    if submission is None:
        raise SubmissionNotFound(f"no submission {submission_id}")
    changed = {k: v for k, v in flags.items() if k in MODERATION_FLAGS and getattr(submission, k) != v}
    for key, value in changed.items():
        setattr(submission, key, value)
    if changed:
        lifecycle.record_event(
            db,
            submission,
            RuleEventKind.MODERATION,
            f"by {admin.name}: " + ", ".join(f"{k}={v}" for k, v in sorted(changed.items())),
            now or utcnow(),
        )
    return submission
