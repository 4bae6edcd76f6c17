"""The hosted benchmark's public facts as a typed, frozen view (what `/api/v1/benchmark` and the
home page show): locations, sessions, tracks with their protocol and rules, and the versions that
scores are computed against. Hidden ground truth never enters it."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy.orm import Session

from app.benchmarks.metrics import METRICS
from app.benchmarks.repository import BenchmarkRepository
from app.benchmarks.service import current_benchmark
from app.scoring import SCORER_VERSION

# The keys of a track's spec that describe how it is scored (shown to participants as is).
PROTOCOL_KEYS = (
    "alignment",
    "monocular_alignment",
    "association",
    "max_diff_s",
    "offset_s",
    "rpe_delta",
    "rpe_unit",
    "rpe_pairs",
    "rpe_pairs_from",
    "drift_lengths_m",
    "ate_thresholds_m",
    "place_recognition",
)


@dataclass(frozen=True)
class SessionFacts:
    name: str
    location: str
    split: str
    role: str
    start_time: str | None
    groundtruth_public: bool
    n_frames: int
    duration_s: float
    length_m: float


@dataclass(frozen=True)
class TrackFacts:
    name: str
    kind: str
    title: str
    description: str
    rank_by: str
    higher_is_better: bool
    sessions: tuple[str, ...]
    pairs: tuple[tuple[str, str], ...] | None  # (mapping, test) session pairs of place recognition
    protocol: dict[str, Any]
    rules: dict[str, Any]


@dataclass(frozen=True)
class BenchmarkFacts:
    name: str
    version: str
    description: str
    locations: tuple[dict[str, Any], ...]
    sessions: tuple[SessionFacts, ...]
    tracks: tuple[TrackFacts, ...]
    rules: dict[str, Any]
    gt_version: int | None
    gt_updated_at: datetime | None
    scorer_version: str


def benchmark_facts(db: Session) -> BenchmarkFacts:
    """The public facts of the hosted benchmark; `NoBenchmark` (404) before one is loaded."""
    benchmark = current_benchmark(db)
    repo = BenchmarkRepository(db)
    version = repo.current_gt_version(benchmark.id)
    sessions = tuple(
        SessionFacts(
            name=s.name,
            location=s.location,
            split=s.split,
            role=s.role,
            start_time=(s.facts or {}).get("start_time"),
            groundtruth_public=s.groundtruth_public,
            n_frames=s.n_frames,
            duration_s=s.duration_s,
            length_m=s.length_m,
        )
        for s in repo.sessions(benchmark.id)
    )
    tracks = []
    for track in repo.tracks(benchmark.id):
        entries = repo.track_entries(track.id)
        spec = track.spec
        pairs = tuple(
            (e.mapping_session.name, e.session.name) for e in entries if e.mapping_session is not None
        )
        rank_by = str(spec["rank_by"])
        tracks.append(
            TrackFacts(
                name=track.name,
                kind=track.kind,
                title=track.title,
                description=str(spec.get("description", "")),
                rank_by=rank_by,
                higher_is_better=METRICS[rank_by].higher_is_better,
                sessions=tuple(e.session.name for e in entries),
                pairs=pairs or None,
                protocol={k: spec[k] for k in PROTOCOL_KEYS if k in spec},
                rules=dict(spec.get("rules") or {}),
            )
        )
    public = benchmark.public_spec
    return BenchmarkFacts(
        name=benchmark.name,
        version=benchmark.version,
        description=benchmark.description,
        locations=tuple(public.get("locations", [])),
        sessions=sessions,
        tracks=tuple(tracks),
        rules=dict(public.get("rules") or {}),
        gt_version=version.number if version is not None else None,
        gt_updated_at=version.created_at if version is not None else None,
        scorer_version=SCORER_VERSION,
    )
