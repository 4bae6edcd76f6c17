"""Rank confidence on the boards (DESIGN §7): the stored interval of scored entries, the identity
resample equal to the stored aggregate, a non-default `rank_by`, and the "tied with the entry ranked
directly above" mark across page boundaries, with a setting filter, on SQLite and PostgreSQL."""

from __future__ import annotations

from itertools import pairwise
from typing import Any

import pytest
from sqlalchemy import select, update
from sqlalchemy.orm import Session

from app.benchmarks.kinds import TrackKind
from app.benchmarks.metrics import METRICS, TRACKS, session_number, stored_value
from app.benchmarks.naming import session_to_filename
from app.leaderboard.service import leaderboard, session_leaderboard
from app.models import AggregateResult, LeaderboardEntry, SessionResult, Track
from app.submissions import confidence, standings
from app.submissions.scoring import score_submission
from tests.leaderboard.fabricate import SETTINGS, fabricate_entries
from tests.service_helpers import (
    TEST_SESSIONS,
    estimate_text,
    make_user,
    submit,
    trajectory_archive,
    zip_archive,
)


def _placerec_archive() -> bytes:
    return zip_archive(
        {
            session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[:: 20 + 10 * i])
            for i, name in enumerate(TEST_SESSIONS)
        }
    )


def _scored(db: Session, track: str, content: bytes, user: Any, method: str = "m1") -> int:
    sub = submit(db, user, content, track=track, method=method)
    outcome = score_submission(db, sub.id, worker_id="w1")
    assert outcome.action == "scored", outcome.error
    sub.published = True
    db.commit()
    return int(sub.id)


def _session_metrics(db: Session, submission_id: int) -> list[dict[str, Any] | None]:
    """The submission's session results in track order (the order the bootstrap resamples)."""
    track_id = db.scalar(
        select(AggregateResult.submission_id).where(AggregateResult.submission_id == submission_id)
    )
    assert track_id is not None
    rows = db.scalars(select(SessionResult).where(SessionResult.submission_id == submission_id)).all()
    by_session = {r.session_id: r.metrics if r.ok else None for r in rows}
    return [by_session[s] for s in sorted(by_session)]


CASES = [
    ("odometry", TrackKind.ODOMETRY, lambda: trajectory_archive(scale=1.01)),
    ("mapping", TrackKind.MAPPING, lambda: trajectory_archive(scale=1.01)),
    ("place-recognition", TrackKind.PLACE_RECOGNITION, _placerec_archive),
]


@pytest.mark.parametrize(("track", "kind", "archive"), CASES, ids=[c[0] for c in CASES])
def test_identity_resample_equals_the_stored_aggregate_for_every_rankable_metric(
    tiny: Session, track: str, kind: TrackKind, archive: Any
) -> None:
    db = tiny
    submission_id = _scored(db, track, archive(), make_user(db))
    aggregate = db.scalars(
        select(AggregateResult).where(AggregateResult.submission_id == submission_id)
    ).one()
    sessions = _session_metrics(db, submission_id)
    assert len(sessions) == 2 and all(s is not None for s in sessions)
    for key in TRACKS[kind].rankable:
        stored = stored_value(aggregate.metrics, key)
        (pooled,) = confidence.pooled_values(key, [sessions])
        if stored is None:
            assert pooled is None, key
        else:
            assert pooled == pytest.approx(stored, rel=1e-12, abs=1e-12), key


@pytest.mark.parametrize(("track", "kind", "archive"), CASES, ids=[c[0] for c in CASES])
def test_a_scored_two_session_entry_stores_the_span_of_its_session_values(
    tiny: Session, track: str, kind: TrackKind, archive: Any
) -> None:
    # Two sessions: a replicate draws {a, a} or {b, b} with probability 1/4 each, so the 2.5th and
    # 97.5th percentiles of the 2000 replicates are the two single-session values.
    db = tiny
    submission_id = _scored(db, track, archive(), make_user(db))
    rank_by = TRACKS[kind].rank_by
    pooling = METRICS[rank_by].pooling
    assert pooling is not None
    sessions = _session_metrics(db, submission_id)
    singles = [confidence.pooled_values(rank_by, [[s, None]])[0] for s in sessions]
    assert all(v is not None for v in singles)
    assert singles[0] != singles[1]
    row = db.get(LeaderboardEntry, submission_id)
    assert row is not None and row.ci_note is None
    assert (row.ci_low, row.ci_high) == (min(singles), max(singles))  # type: ignore[type-var]
    board = leaderboard(db, track)
    (entry,) = board["entries"]
    assert (entry["ci_low"], entry["ci_high"], entry["tied_with_above"]) == (row.ci_low, row.ci_high, False)
    assert entry["ci_low"] <= entry["rank_value"] <= entry["ci_high"]
    assert session_number(sessions[0], pooling.value) is not None


def test_a_non_default_rank_by_gets_its_own_interval(tiny: Session) -> None:
    db = tiny
    track = db.scalars(select(Track).where(Track.name == "mapping")).one()
    track.spec = {**track.spec, "rank_by": "rre_deg"}
    db.commit()
    submission_id = _scored(db, "mapping", trajectory_archive(scale=1.01), make_user(db))
    sessions = _session_metrics(db, submission_id)
    singles = [session_number(s, ("rpe", "rot_deg", "rmse")) for s in sessions]
    row = db.get(LeaderboardEntry, submission_id)
    assert row is not None
    assert row.rank_value == pytest.approx(confidence.pooled_values("rre_deg", [sessions])[0], rel=1e-12)
    assert (row.ci_low, row.ci_high) == (min(singles), max(singles))  # type: ignore[type-var]
    board = leaderboard(db, "mapping")
    assert board["rank_by"] == "rre_deg" and board["entries"][0]["ci_high"] == max(singles)  # type: ignore[type-var]


def test_a_single_session_entry_has_no_interval_and_a_rebuild_keeps_it(tiny: Session) -> None:
    db = tiny
    # One session's file scores; the other cannot be matched (times far outside): incomplete.
    good = estimate_text(1)
    far = "\n".join(f"{1e6 + i} 0 0 0 0 0 0 1" for i in range(50))
    files = {session_to_filename(TEST_SESSIONS[0]): good, session_to_filename(TEST_SESSIONS[1]): far}
    submission_id = _scored(db, "odometry", zip_archive(files), make_user(db))
    row = db.get(LeaderboardEntry, submission_id)
    assert row is not None and row.incomplete
    assert (row.ci_low, row.ci_high, row.ci_note) == (None, None, confidence.NOTE_ONE_SESSION)
    entry = leaderboard(db, "odometry")["entries"][0]
    assert entry["ci_low"] is None and entry["ci_note"] == confidence.NOTE_ONE_SESSION
    assert entry["tied_with_above"] is False
    standings.rebuild_track(db, db.scalars(select(Track).where(Track.name == "odometry")).one())
    db.commit()
    db.expire_all()
    assert db.get(LeaderboardEntry, submission_id).ci_note == confidence.NOTE_ONE_SESSION  # type: ignore[union-attr]


def test_the_per_session_board_shows_no_interval(tiny: Session) -> None:
    db = tiny
    _scored(db, "odometry", trajectory_archive(), make_user(db))
    (entry,) = session_leaderboard(db, "odometry", TEST_SESSIONS[0])["entries"]
    assert entry["ci_low"] is None and entry["tied_with_above"] is False and entry["ci_note"]


# Intervals by rank (1-based) for the tie rule: 2 overlaps 1, 3 does not overlap 2, 4 overlaps 3
# (touching ends count), 5 has none, 6 overlaps 4 but not 5 (the one directly above): not tied.
INTERVALS = {1: (1.0, 2.0), 2: (1.5, 2.5), 3: (3.0, 4.0), 4: (4.0, 5.0), 5: (None, None), 6: (4.5, 6.0)}
TIED = {1: False, 2: True, 3: False, 4: True, 5: False, 6: False}


def _set_intervals(db: Session, ids_in_rank_order: list[int]) -> None:
    for rank, submission_id in enumerate(ids_in_rank_order, start=1):
        low, high = INTERVALS.get(rank, (None, None))
        db.execute(
            update(LeaderboardEntry)
            .where(LeaderboardEntry.submission_id == submission_id)
            .values(ci_low=low, ci_high=high)
        )
    db.commit()


def test_the_tie_mark_is_right_across_page_boundaries(tiny: Session) -> None:
    db = tiny
    fabricate_entries(db, "odometry", 12, users=1)
    order = [e["submission_id"] for e in leaderboard(db, "odometry")["entries"]]
    _set_intervals(db, order)
    # Pages of one entry each: the entry ranked directly above is always on the previous page.
    for rank in range(1, 7):
        (entry,) = leaderboard(db, "odometry", limit=1, offset=rank - 1)["entries"]
        assert entry["rank"] == rank and entry["submission_id"] == order[rank - 1]
        assert (entry["ci_low"], entry["ci_high"]) == INTERVALS[rank]
        assert entry["tied_with_above"] is TIED[rank], rank
    whole = leaderboard(db, "odometry")["entries"]
    assert [e["tied_with_above"] for e in whole[:6]] == [TIED[r] for r in range(1, 7)]


def test_with_a_setting_filter_the_entry_above_is_the_one_above_within_the_setting(tiny: Session) -> None:
    db = tiny
    fabricate_entries(db, "odometry", 20, users=1)  # 4 entries of each of 5 settings
    everyone = [e["submission_id"] for e in leaderboard(db, "odometry")["entries"]]
    # A setting with two entries next to each other in its own ranking but not on the whole board.
    setting, first, second, position = next(
        (s, a["submission_id"], b["submission_id"], i + 1)
        for s in SETTINGS
        for i, (a, b) in enumerate(pairwise(leaderboard(db, "odometry", setting=s)["entries"]))
        if everyone.index(b["submission_id"]) - everyone.index(a["submission_id"]) > 1
    )
    for submission_id in everyone:
        low, high = (1.0, 2.0) if submission_id in (first, second) else (10.0, 11.0)
        db.execute(
            update(LeaderboardEntry)
            .where(LeaderboardEntry.submission_id == submission_id)
            .values(ci_low=low, ci_high=high)
        )
    db.commit()
    (entry,) = leaderboard(db, "odometry", setting=setting, limit=1, offset=position)["entries"]
    assert entry["submission_id"] == second and entry["tied_with_above"] is True
    unfiltered = {e["submission_id"]: e for e in leaderboard(db, "odometry")["entries"]}
    assert unfiltered[second]["tied_with_above"] is False
