"""A loaded benchmark: sessions, tracks and versioned hidden ground truth."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    CheckConstraint,
    Float,
    ForeignKey,
    Integer,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column, relationship

from app.models.base import Base, UTCDateTime, utcnow

TRACK_KINDS = ("odometry", "mapping", "place-recognition")


class Benchmark(Base):
    """`public_spec` holds the benchmark's public facts (benchmark.yaml minus anything hidden)."""

    __tablename__ = "benchmarks"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    version: Mapped[str] = mapped_column(String(50))
    description: Mapped[str] = mapped_column(Text, default="")
    public_spec: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, onupdate=utcnow)

    sessions: Mapped[list[BenchmarkSession]] = relationship(
        back_populates="benchmark", order_by="BenchmarkSession.id", cascade="all, delete-orphan"
    )
    tracks: Mapped[list[Track]] = relationship(
        back_populates="benchmark", order_by="Track.id", cascade="all, delete-orphan"
    )


class GroundTruthVersion(Base):
    """One content version of a benchmark's ground truth; the highest `number` is current.

    `content_hash` is the SHA-256 over every session's ground-truth arrays (name-ordered); loading a
    benchmark whose hash differs from the current version's creates version `number + 1`.
    """

    __tablename__ = "ground_truth_versions"
    __table_args__ = (UniqueConstraint("benchmark_id", "number"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    benchmark_id: Mapped[int] = mapped_column(ForeignKey("benchmarks.id", ondelete="CASCADE"), index=True)
    number: Mapped[int] = mapped_column(Integer)
    content_hash: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class BenchmarkSession(Base):
    """A recorded session (sequence), `<location>/<YYYY-MM-DD_hh-mm-ss>`. Public facts only."""

    __tablename__ = "benchmark_sessions"
    __table_args__ = (UniqueConstraint("benchmark_id", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    benchmark_id: Mapped[int] = mapped_column(ForeignKey("benchmarks.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(200))
    location: Mapped[str] = mapped_column(String(100))
    split: Mapped[str] = mapped_column(String(16))  # train | test
    role: Mapped[str] = mapped_column(String(16))  # mapping | test
    groundtruth_public: Mapped[bool] = mapped_column(Boolean, default=False)
    n_frames: Mapped[int] = mapped_column(Integer, default=0)
    length_m: Mapped[float] = mapped_column(Float, default=0.0)
    duration_s: Mapped[float] = mapped_column(Float, default=0.0)
    facts: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    # Public inputs kept for scoring: image times (KITTI-format submissions, query frames) and the
    # wheel-odometry poses (the optional place-recognition reference).
    timestamps_file_id: Mapped[int | None] = mapped_column(ForeignKey("stored_files.id"))
    odometry_file_id: Mapped[int | None] = mapped_column(ForeignKey("stored_files.id"))

    benchmark: Mapped[Benchmark] = relationship(back_populates="sessions")


class GroundTruthArray(Base):
    """A session's ground truth in one version: .npz with t_ns (N,), positions (N,3), quat_xyzw (N,4)."""

    __tablename__ = "ground_truth_arrays"
    __table_args__ = (UniqueConstraint("gt_version_id", "session_id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    gt_version_id: Mapped[int] = mapped_column(ForeignKey("ground_truth_versions.id", ondelete="CASCADE"))
    session_id: Mapped[int] = mapped_column(
        ForeignKey("benchmark_sessions.id", ondelete="CASCADE"), index=True
    )
    file_id: Mapped[int] = mapped_column(ForeignKey("stored_files.id"))


class Track(Base):
    """A leaderboard with a fixed protocol. `spec` is the track's benchmark.yaml entry; rules are columns."""

    __tablename__ = "tracks"
    __table_args__ = (
        UniqueConstraint("benchmark_id", "name"),
        CheckConstraint("kind IN ('odometry', 'mapping', 'place-recognition')", name="kind"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    benchmark_id: Mapped[int] = mapped_column(ForeignKey("benchmarks.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(100))
    kind: Mapped[str] = mapped_column(String(32))
    title: Mapped[str] = mapped_column(String(200), default="")
    spec: Mapped[dict[str, Any]] = mapped_column(JSON)
    # Anti-overfitting rules (DESIGN §6); NULL = no limit.
    max_per_day: Mapped[int | None] = mapped_column(Integer)
    max_per_month: Mapped[int | None] = mapped_column(Integer)
    min_gap_s: Mapped[float | None] = mapped_column(Float)
    max_rejected_per_day: Mapped[int | None] = mapped_column(Integer)

    benchmark: Mapped[Benchmark] = relationship(back_populates="tracks")
    entries: Mapped[list[TrackSession]] = relationship(
        order_by="TrackSession.position", cascade="all, delete-orphan"
    )


class TrackSession(Base):
    """A session scored by a track; for place recognition, with the location's mapping session."""

    __tablename__ = "track_sessions"
    __table_args__ = (UniqueConstraint("track_id", "session_id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"), index=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("benchmark_sessions.id", ondelete="CASCADE"))
    mapping_session_id: Mapped[int | None] = mapped_column(ForeignKey("benchmark_sessions.id"))
    position: Mapped[int] = mapped_column(Integer)

    session: Mapped[BenchmarkSession] = relationship(foreign_keys=[session_id])
    mapping_session: Mapped[BenchmarkSession | None] = relationship(foreign_keys=[mapping_session_id])
