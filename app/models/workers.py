"""Worker heartbeats: each scoring worker writes its row in the background, health reads them."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from app.models.base import Base, UTCDateTime, utcnow


class WorkerHeartbeat(Base):
    """The last sign of life of one Celery worker node (`celery@host`), upserted every few seconds.

    A worker is alive while `seen_at` is younger than a few beat intervals; a clean shutdown deletes
    its row, a killed worker's row simply ages out (and is pruned by the next beats of others)."""

    __tablename__ = "worker_heartbeats"

    hostname: Mapped[str] = mapped_column(String(200), primary_key=True)
    pid: Mapped[int] = mapped_column(Integer)
    started_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    seen_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, index=True)
    beats: Mapped[int] = mapped_column(Integer, default=0)
