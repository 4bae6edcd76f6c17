"""/api/v1/benchmark: public facts only (sessions, tracks, rules); hidden ground truth never leaves."""

from __future__ import annotations

from fastapi import APIRouter

from app.benchmarks.repository import BenchmarkRepository
from app.benchmarks.schemas import BenchmarkRead, SessionRead, TrackRead
from app.benchmarks.spec import RANK_METRICS
from app.core.deps import SessionDep
from app.scoring import SCORER_VERSION
from app.submissions.service import current_benchmark

router = APIRouter(tags=["benchmark"])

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


@router.get("/benchmark", response_model=BenchmarkRead)
def read_benchmark(db: SessionDep) -> BenchmarkRead:
    benchmark = current_benchmark(db)
    repo = BenchmarkRepository(db)
    version = repo.current_gt_version(benchmark.id)
    sessions = [
        SessionRead(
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
    ]
    tracks = []
    for track in repo.tracks(benchmark.id):
        entries = repo.track_entries(track.id)
        spec = track.spec
        pairs = [(e.mapping_session.name, e.session.name) for e in entries if e.mapping_session is not None]
        tracks.append(
            TrackRead(
                name=track.name,
                kind=track.kind,
                title=track.title,
                description=str(spec.get("description", "")),
                rank_by=str(spec["rank_by"]),
                higher_is_better=RANK_METRICS[str(spec["rank_by"])],
                sessions=[e.session.name for e in entries],
                pairs=pairs or None,
                protocol={k: spec[k] for k in PROTOCOL_KEYS if k in spec},
                rules=dict(spec.get("rules") or {}),
            )
        )
    public = benchmark.public_spec
    return BenchmarkRead(
        name=benchmark.name,
        version=benchmark.version,
        description=benchmark.description,
        locations=list(public.get("locations", [])),
        sessions=sessions,
        tracks=tracks,
        rules=dict(public.get("rules") or {}),
        gt_version=version.number if version is not None else None,
        gt_updated_at=version.created_at if version is not None else None,
        scorer_version=SCORER_VERSION,
    )
