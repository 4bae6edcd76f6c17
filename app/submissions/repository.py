"""Queries on methods, submissions, results and rule events (the quota's are in quota_repository)."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any, cast

from sqlalchemy import (
    ColumnElement,
    Float,
    Row,
    Select,
    Subquery,
    and_,
    case,
    delete,
    func,
    or_,
    select,
)
from sqlalchemy.ext.compiler import compiles
from sqlalchemy.orm import Session
from sqlalchemy.sql.compiler import SQLCompiler
from sqlalchemy.sql.functions import FunctionElement

from app.models import (
    QUOTA_STATUSES,
    AggregateResult,
    GroundTruthVersion,
    Method,
    ResultFigure,
    RuleEvent,
    RuleEventKind,
    SessionResult,
    StoredFile,
    Submission,
    SubmissionStatus,
    Track,
    User,
)

__all__ = ["QUOTA_STATUSES", "MethodRepository", "SubmissionRepository"]


def shown_aggregates(current: ColumnElement[bool], *where: ColumnElement[bool]) -> Subquery:
    """Per submission matching `where` (on `Submission` and its `Track`), the id of the aggregate
    it is shown and ranked with: the one meeting `current` (the current ground-truth and scorer
    versions) when it exists, otherwise its most recent one (highest id: a scoring run replaces its
    rows). Columns `submission_id`, `aggregate_id`; submissions without results have no row."""
    return (
        select(
            AggregateResult.submission_id.label("submission_id"),
            func.coalesce(func.max(case((current, AggregateResult.id))), func.max(AggregateResult.id)).label(
                "aggregate_id"
            ),
        )
        .join(Submission, Submission.id == AggregateResult.submission_id)
        .join(Track, Track.id == Submission.track_id)
        .where(*where)
        .group_by(AggregateResult.submission_id)
        .subquery()
    )


class seconds_between(FunctionElement[float]):  # noqa: N801 (an SQL function, named like one)
    """`end - start` in seconds (float) for two `UTCDateTime` columns, on PostgreSQL and SQLite."""

    type = Float()
    inherit_cache = True


@compiles(seconds_between)
def _seconds_between_postgresql(element: seconds_between, compiler: SQLCompiler, **kw: object) -> str:
    start, end = list(element.clauses)
    return f"EXTRACT(EPOCH FROM ({compiler.process(end, **kw)} - {compiler.process(start, **kw)}))"


@compiles(seconds_between, "sqlite")
def _seconds_between_sqlite(element: seconds_between, compiler: SQLCompiler, **kw: object) -> str:
    # SQLite stores the UTC times as ISO text; julianday() reads it (to ~10 microseconds here).
    start, end = list(element.clauses)
    return (
        f"((julianday({compiler.process(end, **kw)}) - julianday({compiler.process(start, **kw)})) * 86400.0)"
    )


def _median(values: Select[Any]) -> ColumnElement[float | None]:
    """The median of the one-column query `values` (None when empty), as a scalar subquery written
    with window functions only, so the same SQL runs on SQLite (no percentile_cont) and PostgreSQL:
    the mean of the middle value (odd count) or the two middle values (even count)."""
    inner = values.subquery()
    value = inner.c[0]
    ranked = select(
        value.label("v"),
        func.row_number().over(order_by=value).label("rn"),
        func.count().over().label("n"),
    ).subquery()
    middle = ranked.c.rn.in_([(ranked.c.n + 1) // 2, (ranked.c.n + 2) // 2])
    return select(func.avg(ranked.c.v)).where(middle).scalar_subquery()


class MethodRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def by_name(self, user_id: int, name: str) -> Method | None:
        return self.db.scalars(select(Method).where(Method.user_id == user_id, Method.name == name)).first()

    def get(self, method_id: int) -> Method | None:
        return self.db.get(Method, method_id)

    def of_user(self, user_id: int) -> Sequence[Method]:
        return self.db.scalars(select(Method).where(Method.user_id == user_id).order_by(Method.id)).all()

    def add(self, method: Method) -> Method:
        self.db.add(method)
        self.db.flush()
        return method

    def has_public_entry(self, method_id: int, now: datetime) -> bool:
        """Whether any submission of the method is public and names it: published, not hidden,
        not expired (`service.is_public`) and not anonymous."""
        public = select(Submission.id).where(
            Submission.method_id == method_id,
            Submission.published.is_(True),
            Submission.hidden.is_(False),
            Submission.anonymous.is_(False),
            or_(Submission.expires_at.is_(None), Submission.expires_at > now),
        )
        return bool(self.db.scalar(select(public.exists())))


class SubmissionRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def get(self, submission_id: int) -> Submission | None:
        return self.db.get(Submission, submission_id)

    def get_for_update(self, submission_id: int) -> Submission | None:
        """The row, locked until commit (PostgreSQL FOR UPDATE; SQLite holds the database write lock)."""
        return self.db.scalars(
            select(Submission)
            .where(Submission.id == submission_id)
            .with_for_update()
            .execution_options(populate_existing=True)
        ).first()

    def add(self, submission: Submission) -> Submission:
        self.db.add(submission)
        self.db.flush()
        return submission

    def summaries_of_user(
        self, user_id: int, scorer_version: str, *, track_id: int | None = None, limit: int = 200
    ) -> Sequence[Row[Submission, str, str, float | None, bool | None]]:
        """The user's newest submissions as rows (submission, track name, method name, rank value,
        complete), in one statement. The results are those `service.results_of` picks: for the
        current ground-truth version of the submission's benchmark and `scorer_version` when they
        exist, otherwise the most recent ones (highest id); both None without results."""
        current_gt = (
            select(GroundTruthVersion.id)
            .where(GroundTruthVersion.benchmark_id == Track.benchmark_id)
            .order_by(GroundTruthVersion.number.desc())
            .limit(1)
            .correlate(Track)
            .scalar_subquery()
        )
        current = and_(
            AggregateResult.gt_version_id == current_gt, AggregateResult.scorer_version == scorer_version
        )
        chosen = shown_aggregates(current, Submission.user_id == user_id)
        query = (
            select(Submission, Track.name, Method.name, AggregateResult.rank_value, AggregateResult.complete)
            .join(Track, Track.id == Submission.track_id)
            .join(Method, Method.id == Submission.method_id)
            .outerjoin(chosen, chosen.c.submission_id == Submission.id)
            .outerjoin(AggregateResult, AggregateResult.id == chosen.c.aggregate_id)
            .where(Submission.user_id == user_id)
        )
        if track_id is not None:
            query = query.where(Submission.track_id == track_id)
        rows = self.db.execute(query.order_by(Submission.id.desc()).limit(limit)).all()
        # The outer join leaves rank value and completeness NULL for a submission without results.
        return cast(Sequence[Row[Submission, str, str, float | None, bool | None]], rows)

    def of_method(self, method_id: int, *, limit: int = 500) -> Sequence[Row[Submission, str]]:
        """A method's newest submissions with their track names, newest first (one statement)."""
        return self.db.execute(
            select(Submission, Track.name)
            .join(Track, Track.id == Submission.track_id)
            .where(Submission.method_id == method_id)
            .order_by(Submission.id.desc())
            .limit(limit)
        ).all()

    def result_versions(self, submission_ids: Sequence[int]) -> Sequence[Row[AggregateResult, int]]:
        """Every result set (aggregate) of these submissions with its ground-truth version number,
        oldest first (one statement; the scoring and re-scoring history)."""
        if not submission_ids:
            return ()
        return self.db.execute(
            select(AggregateResult, GroundTruthVersion.number)
            .join(GroundTruthVersion, GroundTruthVersion.id == AggregateResult.gt_version_id)
            .where(AggregateResult.submission_id.in_(list(submission_ids)))
            .order_by(AggregateResult.id)
        ).all()

    def moderation_page(
        self,
        *,
        status: str | None,
        track_id: int | None,
        flagged: bool | None,
        limit: int,
        offset: int,
    ) -> tuple[Sequence[Row[Submission, str, str, str]], int]:
        """Submissions for the admin table, newest first, with (track, method, owner) names, and
        the number matching the filters (two statements whatever the page size)."""
        where: list[ColumnElement[bool]] = []
        if status is not None:
            where.append(Submission.status == status)
        if track_id is not None:
            where.append(Submission.track_id == track_id)
        if flagged is not None:
            where.append(Submission.flagged.is_(flagged))
        rows = self.db.execute(
            select(Submission, Track.name, Method.name, User.name)
            .join(Track, Track.id == Submission.track_id)
            .join(Method, Method.id == Submission.method_id)
            .join(User, User.id == Submission.user_id)
            .where(*where)
            .order_by(Submission.id.desc())
            .limit(limit)
            .offset(offset)
        ).all()
        total = int(self.db.scalar(select(func.count()).select_from(Submission).where(*where)) or 0)
        return rows, total

    def stale_queued(self, sent_before: datetime) -> Sequence[Submission]:
        return self.db.scalars(
            select(Submission)
            .where(
                Submission.status.in_([SubmissionStatus.QUEUED.value, SubmissionStatus.RECEIVED.value]),
                (Submission.last_sent_at.is_(None)) | (Submission.last_sent_at < sent_before),
            )
            .order_by(Submission.id)
            .with_for_update(skip_locked=True)
        ).all()

    def expired_leases(self, now: datetime) -> Sequence[Submission]:
        return self.db.scalars(
            select(Submission)
            .where(
                Submission.status == SubmissionStatus.RUNNING.value,
                (Submission.lease_expires_at.is_(None)) | (Submission.lease_expires_at < now),
            )
            .order_by(Submission.id)
            .with_for_update(skip_locked=True)
        ).all()

    def of_track_with_status(self, track_ids: Sequence[int], statuses: Sequence[str]) -> Sequence[Submission]:
        return self.db.scalars(
            select(Submission)
            .where(Submission.track_id.in_(track_ids), Submission.status.in_([str(s) for s in statuses]))
            .order_by(Submission.id)
        ).all()

    # ---- results ----
    def aggregate(
        self, submission_id: int, gt_version_id: int, scorer_version: str
    ) -> AggregateResult | None:
        return self.db.scalars(
            select(AggregateResult).where(
                AggregateResult.submission_id == submission_id,
                AggregateResult.gt_version_id == gt_version_id,
                AggregateResult.scorer_version == scorer_version,
            )
        ).first()

    def latest_aggregate(self, submission_id: int) -> AggregateResult | None:
        return self.db.scalars(
            select(AggregateResult)
            .where(AggregateResult.submission_id == submission_id)
            .order_by(AggregateResult.id.desc())
            .limit(1)
        ).first()

    def aggregates(self, submission_id: int) -> Sequence[AggregateResult]:
        return self.db.scalars(
            select(AggregateResult)
            .where(AggregateResult.submission_id == submission_id)
            .order_by(AggregateResult.id)
        ).all()

    def session_results(
        self, submission_id: int, gt_version_id: int, scorer_version: str
    ) -> Sequence[SessionResult]:
        return self.db.scalars(
            select(SessionResult)
            .where(
                SessionResult.submission_id == submission_id,
                SessionResult.gt_version_id == gt_version_id,
                SessionResult.scorer_version == scorer_version,
            )
            .order_by(SessionResult.id)
        ).all()

    def delete_results(self, submission_id: int, gt_version_id: int, scorer_version: str) -> None:
        """Remove a (partial) result set for these versions so that a re-run leaves exactly one
        (with its figures and their stored files)."""
        rows = self.session_results(submission_id, gt_version_id, scorer_version)
        figures = self.figures_of_results([row.id for row in rows])
        if figures:
            file_ids = [f.file_id for f in figures]
            for figure in figures:
                self.db.delete(figure)
            self.db.flush()
            self.db.execute(delete(StoredFile).where(StoredFile.id.in_(file_ids)))
        for row in rows:
            self.db.delete(row)
        aggregate = self.aggregate(submission_id, gt_version_id, scorer_version)
        if aggregate is not None:
            self.db.delete(aggregate)
        self.db.flush()

    def figures_of_results(self, result_ids: Sequence[int]) -> Sequence[ResultFigure]:
        """The figures of these session results (one statement), by result then name."""
        if not result_ids:
            return []
        return self.db.scalars(
            select(ResultFigure)
            .where(ResultFigure.session_result_id.in_(list(result_ids)))
            .order_by(ResultFigure.session_result_id, ResultFigure.id)
        ).all()

    def figure_of_submission(
        self, submission_id: int, figure_id: int
    ) -> tuple[ResultFigure, SessionResult] | None:
        """A figure with its result row, if it belongs to one of this submission's results."""
        row = self.db.execute(
            select(ResultFigure, SessionResult)
            .join(SessionResult, SessionResult.id == ResultFigure.session_result_id)
            .where(ResultFigure.id == figure_id, SessionResult.submission_id == submission_id)
        ).first()
        return (row[0], row[1]) if row is not None else None

    def add_event(self, event: RuleEvent) -> None:
        self.db.add(event)

    def count_by_status(self) -> dict[str, int]:
        rows = self.db.execute(select(Submission.status, func.count()).group_by(Submission.status)).all()
        counts = {s.value: 0 for s in SubmissionStatus}
        counts.update({str(status): int(n) for status, n in rows})
        return counts

    def upload_to_score_medians(
        self, since: datetime, last: int
    ) -> tuple[float | None, int, float | None, int]:
        """Median seconds from upload (`created_at`) to score (`finished_at`) of the submissions
        scored since `since`, and of the `last` most recently scored ones, with how many each
        median is over: (median_since, n_since, median_last, n_last), in one statement.

        Only first scorings count: a submission the host re-scored (a `rescore` rule event) has the
        re-score's finish time, days after its upload, and is left out."""
        rescored = (
            select(RuleEvent.id)
            .where(RuleEvent.submission_id == Submission.id, RuleEvent.kind == RuleEventKind.RESCORE.value)
            .exists()
        )
        first_scorings = (
            Submission.status == SubmissionStatus.SCORED.value,
            Submission.finished_at.is_not(None),
            ~rescored,
        )
        waited = seconds_between(Submission.created_at, Submission.finished_at)
        in_window = select(waited).where(*first_scorings, Submission.finished_at >= since)
        latest = select(waited).where(*first_scorings).order_by(Submission.finished_at.desc()).limit(last)
        n_window = select(func.count()).select_from(in_window.subquery()).scalar_subquery()
        n_latest = select(func.count()).select_from(latest.subquery()).scalar_subquery()
        row = self.db.execute(select(_median(in_window), n_window, _median(latest), n_latest)).one()
        median_since, n_since, median_last, n_last = row
        return (
            float(median_since) if median_since is not None else None,
            int(n_since),
            float(median_last) if median_last is not None else None,
            int(n_last),
        )

    def finished_since(self, since: datetime) -> int:
        return int(
            self.db.scalar(
                select(func.count()).select_from(Submission).where(Submission.finished_at >= since)
            )
            or 0
        )
