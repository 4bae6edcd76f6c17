"""The method page's view: a method's metadata and citation, its places on the public boards and
the history of its submissions and of their (re-)scorings with the versions behind each number.

Visibility is `app.submissions.views.method_view`'s: the owner and admins always, others once one of
the method's submissions is public and not anonymous (otherwise the same 404 as for a missing
method). Others see only the method's public, non-anonymous submissions; the owner and admins see
all of them, private and withdrawn ones included. A fixed number of statements whatever the number
of submissions: the method, its submissions, their result sets, its board places, the tracks.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from sqlalchemy.orm import Session

from app.benchmarks import service as benchmarks
from app.benchmarks.kinds import TrackKind
from app.benchmarks.metrics import COLUMNS
from app.benchmarks.repository import BenchmarkRepository
from app.leaderboard.repository import LeaderboardRepository
from app.models import User, utcnow
from app.scoring import SCORER_VERSION
from app.submissions import service as submissions
from app.submissions.bibtex import generated_bibtex
from app.submissions.repository import SubmissionRepository
from app.submissions.views import MethodView, method_view


@dataclass(frozen=True)
class BoardPlaceView:
    """One public entry of the method on its track's board."""

    submission_id: int
    track: str
    rank: int
    total: int  # entries on the board that everyone sees
    rank_by_label: str
    rank_by_unit: str
    higher_is_better: bool
    rank_value: float | None
    complete: bool
    gt_version: int
    scorer_version: str


@dataclass(frozen=True)
class ScoringView:
    """One result set of a submission: a scoring or a re-scoring, and the versions it used."""

    gt_version: int
    scorer_version: str
    complete: bool
    rank_value: float | None
    created_at: datetime
    current: bool  # for the benchmark's current ground truth and the running scorer


@dataclass(frozen=True)
class MethodSubmissionView:
    id: int
    track: str
    status: str
    published: bool
    hidden: bool
    anonymous: bool
    verified: bool
    is_baseline: bool
    created_at: datetime
    finished_at: datetime | None
    scorings: tuple[ScoringView, ...]  # oldest first


@dataclass(frozen=True)
class MethodPageView:
    method: MethodView
    bibtex: str  # the owner's entry, or the generated one
    bibtex_generated: bool
    places: tuple[BoardPlaceView, ...]
    submissions: tuple[MethodSubmissionView, ...]  # newest first
    can_edit: bool  # the viewer owns the method


def method_page(
    db: Session, method_id: int, viewer: User | None, *, now: datetime | None = None
) -> MethodPageView:
    """The method page of `method_id` as `viewer` may see it (module docstring)."""
    now = now or utcnow()
    method = method_view(db, method_id, viewer, now=now)
    manages = viewer is not None and (viewer.is_admin or viewer.id == method.user_id)
    repo = SubmissionRepository(db)
    rows = [
        (submission, track)
        for submission, track in repo.of_method(method.id)
        if manages or (submissions.is_public(submission, now) and not submission.anonymous)
    ]
    benchmark = benchmarks.current_benchmark(db)
    bench_repo = BenchmarkRepository(db)
    current = bench_repo.current_gt_version(benchmark.id)
    scorings: dict[int, list[ScoringView]] = {}
    for aggregate, gt_number in repo.result_versions([s.id for s, _ in rows]):
        scorings.setdefault(aggregate.submission_id, []).append(
            ScoringView(
                gt_version=gt_number,
                scorer_version=aggregate.scorer_version,
                complete=aggregate.complete,
                rank_value=aggregate.rank_value,
                created_at=aggregate.created_at,
                current=current is not None
                and aggregate.gt_version_id == current.id
                and aggregate.scorer_version == SCORER_VERSION,
            )
        )
    tracks = {t.name: t for t in bench_repo.tracks(benchmark.id)}
    places = []
    for entry, rank, total, track_name, gt_number in LeaderboardRepository(db).places_of_method(
        method.id, now
    ):
        track = tracks[track_name]
        spec = benchmarks.track_spec(track)
        column = next((c for c in COLUMNS[TrackKind(track.kind)] if c.key == spec.rank_by), None)
        places.append(
            BoardPlaceView(
                submission_id=entry.submission_id,
                track=track_name,
                rank=int(rank),
                total=int(total),
                rank_by_label=column.label if column is not None else spec.rank_by,
                rank_by_unit=column.unit if column is not None else "",
                higher_is_better=spec.higher_is_better,
                rank_value=entry.rank_value,
                complete=not entry.incomplete,
                gt_version=gt_number,
                scorer_version=entry.scorer_version,
            )
        )
    bibtex = method.bibtex or generated_bibtex(
        method_id=method.id,
        name=method.name,
        authors=[method.owner],
        year=min((s.created_at for s, _ in rows), default=now).year,
        url=method.paper_url or method.code_url,
        note=f"{method.setting or 'results'} on the Segway DRIVE benchmark (drivebench method {method.id})",
    )
    return MethodPageView(
        method=method,
        bibtex=bibtex,
        bibtex_generated=not method.bibtex,
        places=tuple(places),
        submissions=tuple(
            MethodSubmissionView(
                id=s.id,
                track=track,
                status=str(s.status),
                published=s.published,
                hidden=s.hidden,
                anonymous=s.anonymous,
                verified=s.verified,
                is_baseline=s.is_baseline,
                created_at=s.created_at,
                finished_at=s.finished_at,
                scorings=tuple(scorings.get(s.id, ())),
            )
            for s, track in rows
        ),
        can_edit=viewer is not None and viewer.id == method.user_id,
    )
