"""Queries on loaded benchmarks, their sessions, tracks and ground-truth versions."""

from __future__ import annotations

from collections.abc import Sequence

from sqlalchemy import select
from sqlalchemy.orm import Session, aliased

from app.models import (
    Benchmark,
    BenchmarkSession,
    GroundTruthArray,
    GroundTruthVersion,
    Track,
    TrackSession,
)


class BenchmarkRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def by_name(self, name: str) -> Benchmark | None:
        return self.db.scalars(select(Benchmark).where(Benchmark.name == name)).first()

    def all(self) -> Sequence[Benchmark]:
        return self.db.scalars(select(Benchmark).order_by(Benchmark.id)).all()

    def the_only(self) -> Benchmark | None:
        """The benchmark the service hosts (the most recently created when several are loaded)."""
        return self.db.scalars(select(Benchmark).order_by(Benchmark.id.desc()).limit(1)).first()

    def add(self, benchmark: Benchmark) -> Benchmark:
        self.db.add(benchmark)
        self.db.flush()
        return benchmark

    # ---- sessions ----
    def sessions(self, benchmark_id: int) -> Sequence[BenchmarkSession]:
        return self.db.scalars(
            select(BenchmarkSession)
            .where(BenchmarkSession.benchmark_id == benchmark_id)
            .order_by(BenchmarkSession.id)
        ).all()

    # ---- tracks ----
    def tracks(self, benchmark_id: int) -> Sequence[Track]:
        return self.db.scalars(
            select(Track).where(Track.benchmark_id == benchmark_id).order_by(Track.id)
        ).all()

    def track_by_name(self, benchmark_id: int, name: str) -> Track | None:
        return self.db.scalars(
            select(Track).where(Track.benchmark_id == benchmark_id, Track.name == name)
        ).first()

    def track_session_names(self, track_id: int) -> list[tuple[str, str | None]]:
        """(session name, its mapping session's name or None) of each session the track scores,
        in track order, in one query."""
        mapping = aliased(BenchmarkSession)
        rows = self.db.execute(
            select(BenchmarkSession.name, mapping.name)
            .select_from(TrackSession)
            .join(BenchmarkSession, BenchmarkSession.id == TrackSession.session_id)
            .outerjoin(mapping, mapping.id == TrackSession.mapping_session_id)
            .where(TrackSession.track_id == track_id)
            .order_by(TrackSession.position)
        ).all()
        return [(row[0], row[1]) for row in rows]

    def track_entries(self, track_id: int) -> Sequence[TrackSession]:
        return self.db.scalars(
            select(TrackSession).where(TrackSession.track_id == track_id).order_by(TrackSession.position)
        ).all()

    # ---- ground truth ----
    def current_gt_version(self, benchmark_id: int) -> GroundTruthVersion | None:
        return self.db.scalars(
            select(GroundTruthVersion)
            .where(GroundTruthVersion.benchmark_id == benchmark_id)
            .order_by(GroundTruthVersion.number.desc())
            .limit(1)
        ).first()

    def gt_versions(self, benchmark_id: int) -> Sequence[GroundTruthVersion]:
        return self.db.scalars(
            select(GroundTruthVersion)
            .where(GroundTruthVersion.benchmark_id == benchmark_id)
            .order_by(GroundTruthVersion.number)
        ).all()

    def gt_array(self, gt_version_id: int, session_id: int) -> GroundTruthArray | None:
        return self.db.scalars(
            select(GroundTruthArray).where(
                GroundTruthArray.gt_version_id == gt_version_id, GroundTruthArray.session_id == session_id
            )
        ).first()
