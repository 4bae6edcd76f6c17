"""Queries of the operations views: worker heartbeats and submission counts by status."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from app.models import Submission, SubmissionStatus, Track, WorkerHeartbeat


class HeartbeatRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def beat(self, hostname: str, pid: int, now: datetime) -> WorkerHeartbeat:
        """Insert or refresh the row of `hostname` (one writer per node name, so no race to guard)."""
        row = self.db.get(WorkerHeartbeat, hostname)
        if row is None or row.pid != pid:
            if row is not None:
                self.db.delete(row)
                self.db.flush()
            row = WorkerHeartbeat(hostname=hostname, pid=pid, started_at=now, seen_at=now, beats=1)
            self.db.add(row)
        else:
            row.seen_at = now
            row.beats += 1
        self.db.flush()
        return row

    def remove(self, hostname: str, pid: int) -> None:
        self.db.execute(
            delete(WorkerHeartbeat).where(WorkerHeartbeat.hostname == hostname, WorkerHeartbeat.pid == pid)
        )

    def prune(self, older_than: datetime) -> int:
        """Delete rows not refreshed since `older_than` (workers gone without a clean shutdown)."""
        result = self.db.execute(delete(WorkerHeartbeat).where(WorkerHeartbeat.seen_at < older_than))
        return int(getattr(result, "rowcount", 0) or 0)

    def all(self) -> Sequence[WorkerHeartbeat]:
        return self.db.scalars(select(WorkerHeartbeat).order_by(WorkerHeartbeat.hostname)).all()

    def count_alive(self, since: datetime) -> int:
        query = select(func.count()).select_from(WorkerHeartbeat).where(WorkerHeartbeat.seen_at >= since)
        return int(self.db.scalar(query) or 0)


class SubmissionCountRepository:
    def __init__(self, db: Session) -> None:
        self.db = db

    def by_track_and_status(self) -> list[tuple[str, str, int]]:
        """(track name, status, count) for every pair that has submissions: one GROUP BY."""
        query = (
            select(Track.name, Submission.status, func.count())
            .join(Track, Track.id == Submission.track_id)
            .group_by(Track.name, Submission.status)
        )
        return [(str(track), str(status), int(n)) for track, status, n in self.db.execute(query).all()]

    def oldest_queued_at(self) -> datetime | None:
        query = select(func.min(Submission.queued_at)).where(
            Submission.status == SubmissionStatus.QUEUED.value
        )
        value: datetime | None = self.db.scalar(query)
        return value
