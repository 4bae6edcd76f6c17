"""The precomputed read model (DESIGN §2 "Reads are precomputed"): pages of the ranking equal a
ranking computed from scratch, a page costs a fixed number of queries, and the rows follow every
change of results and versions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import event, select, update
from sqlalchemy.orm import Session

from app.leaderboard.service import leaderboard, session_leaderboard
from app.models import AggregateResult, LeaderboardEntry, LeaderboardSessionEntry, Submission, Track
from app.submissions import standings
from app.submissions.scoring import score_submission
from tests.leaderboard.fabricate import fabricate_entries
from tests.service_helpers import TEST_SESSIONS, load_tiny, make_user, submit, trajectory_archive


def _reference_order(db: Session, track: str) -> list[int]:
    """Published, visible submissions ranked from their aggregate rows by DESIGN §5, in Python."""
    rows = db.execute(
        select(Submission.id, Submission.created_at, AggregateResult.complete, AggregateResult.rank_value)
        .join(AggregateResult, AggregateResult.submission_id == Submission.id)
        .join(Track, Track.id == Submission.track_id)
        .where(Track.name == track, Submission.published.is_(True), Submission.hidden.is_(False))
    ).all()
    return [
        r.id
        for r in sorted(
            rows,
            key=lambda r: (not r.complete, r.rank_value is None, r.rank_value or 0.0, r.created_at, r.id),
        )
    ]


def test_pages_concatenate_to_the_reference_ranking_with_ranks_and_total(tiny: Session) -> None:
    fabricate_entries(tiny, "odometry", 250)
    expected = _reference_order(tiny, "odometry")
    assert len(expected) == 250
    pages = [leaderboard(tiny, "odometry", limit=100, offset=offset) for offset in (0, 100, 200)]
    assert [p["total"] for p in pages] == [250, 250, 250]
    assert [len(p["entries"]) for p in pages] == [100, 100, 50]
    entries = [e for p in pages for e in p["entries"]]
    assert [e["submission_id"] for e in entries] == expected
    assert [e["rank"] for e in entries] == list(range(1, 251))
    whole = leaderboard(tiny, "odometry")
    assert [e["submission_id"] for e in whole["entries"]] == expected
    assert whole["total"] == 250
    assert leaderboard(tiny, "odometry", limit=100, offset=300)["entries"] == []


def test_setting_filter_ranks_within_the_setting(tiny: Session) -> None:
    fabricate_entries(tiny, "odometry", 60)
    board = leaderboard(tiny, "odometry", setting="stereo", limit=5)
    assert board["total"] == 12
    assert {e["setting"] for e in board["entries"]} == {"stereo"}
    assert [e["rank"] for e in board["entries"]] == [1, 2, 3, 4, 5]


def _count_queries(db: Session, call: Any) -> int:
    statements: list[str] = []

    def count(*args: Any) -> None:
        statements.append(args[2])

    db.commit()  # each measurement starts its own transaction (BEGIN is a statement on SQLite)
    db.expunge_all()
    engine = db.get_bind()
    event.listen(engine, "before_cursor_execute", count)
    try:
        call()
    finally:
        event.remove(engine, "before_cursor_execute", count)
    return len(statements)


def test_a_page_costs_the_same_queries_for_10_or_500_entries(tiny: Session) -> None:
    fabricate_entries(tiny, "odometry", 600)
    small = _count_queries(tiny, lambda: leaderboard(tiny, "odometry", limit=10, offset=10))
    large = _count_queries(tiny, lambda: leaderboard(tiny, "odometry", limit=500, offset=10))
    assert small == large
    assert small <= 9  # 8 + the list of the sessions the track scores (its per-session boards)


def test_hiding_and_unpublishing_show_at_once_without_a_refresh(tiny: Session) -> None:
    ids = fabricate_entries(tiny, "odometry", 30)
    top = leaderboard(tiny, "odometry", limit=3)["entries"]
    tiny.execute(update(Submission).where(Submission.id == top[0]["submission_id"]).values(hidden=True))
    tiny.execute(update(Submission).where(Submission.id == top[1]["submission_id"]).values(published=False))
    tiny.commit()
    after = leaderboard(tiny, "odometry", limit=3)
    assert after["total"] == 28
    assert after["entries"][0]["submission_id"] == top[2]["submission_id"]
    assert len(ids) == 30


def _rows(db: Session) -> tuple[list[tuple[Any, ...]], list[tuple[Any, ...]]]:
    entries = db.execute(
        select(
            LeaderboardEntry.submission_id,
            LeaderboardEntry.aggregate_id,
            LeaderboardEntry.incomplete,
            LeaderboardEntry.missing,
            LeaderboardEntry.sort_value,
            LeaderboardEntry.columns,
        ).order_by(LeaderboardEntry.submission_id)
    ).all()
    sessions = db.execute(
        select(
            LeaderboardSessionEntry.submission_id,
            LeaderboardSessionEntry.session_id,
            LeaderboardSessionEntry.incomplete,
            LeaderboardSessionEntry.sort_value,
            LeaderboardSessionEntry.columns,
        ).order_by(LeaderboardSessionEntry.submission_id, LeaderboardSessionEntry.session_id)
    ).all()
    return [tuple(r) for r in entries], [tuple(r) for r in sessions]


def test_incremental_refreshes_equal_a_rebuild_after_scoring_and_a_new_ground_truth(
    tiny: Session, tmp_path: Path
) -> None:
    db = tiny
    alice = make_user(db, "alice")
    ids = []
    for i, scale in enumerate((1.05, 1.01, 1.02)):
        sub = submit(db, alice, trajectory_archive(scale=scale), method=f"m{i}")
        assert score_submission(db, sub.id, worker_id="w").action == "scored"
        sub.published = True
        db.commit()
        ids.append(sub.id)
    # A new ground-truth version: entries keep ranking on their old results until re-scored.
    load_tiny(db, tmp_path / "bench2", gt_phase=0.5)
    assert [t.name for t in standings.stale_tracks(db)] == ["odometry", "mapping", "place-recognition"]
    standings.ensure_current(db)
    db.commit()
    assert standings.stale_tracks(db) == []
    rescored = db.get(Submission, ids[1])
    assert rescored is not None
    rescored.status = "queued"
    db.commit()
    assert score_submission(db, ids[1], worker_id="w").action == "scored"
    db.commit()
    incremental = _rows(db)
    board = leaderboard(db, "odometry")
    assert [e["current_versions"] for e in board["entries"] if e["submission_id"] == ids[1]] == [True]
    assert sum(e["current_versions"] for e in board["entries"]) == 1

    track = db.scalars(select(Track).where(Track.name == "odometry")).one()
    standings.rebuild_track(db, track)
    db.commit()
    assert _rows(db) == incremental
    assert len(incremental[0]) == 3
    assert len(incremental[1]) == 3 * len(TEST_SESSIONS)


def test_session_board_pages_follow_the_session_metric(tiny: Session) -> None:
    db = tiny
    alice = make_user(db, "alice")
    for i, scale in enumerate((1.05, 1.01, 1.03)):
        sub = submit(db, alice, trajectory_archive(scale=scale), method=f"m{i}")
        assert score_submission(db, sub.id, worker_id="w").action == "scored"
        sub.published = True
        db.commit()
    full = session_leaderboard(db, "odometry", TEST_SESSIONS[0])
    values = [e["metrics"]["t_err_pct"] for e in full["entries"]]
    assert values == sorted(values)
    assert full["total"] == 3
    page = session_leaderboard(db, "odometry", TEST_SESSIONS[0], limit=2, offset=1)
    assert [e["submission_id"] for e in page["entries"]] == [e["submission_id"] for e in full["entries"][1:]]
    assert [e["rank"] for e in page["entries"]] == [2, 3]
    assert page["total"] == 3


def test_a_different_scorer_version_marks_every_board_stale(tiny: Session, monkeypatch: Any) -> None:
    standings.ensure_current(tiny)
    tiny.commit()
    assert standings.stale_tracks(tiny) == []
    monkeypatch.setattr(standings, "SCORER_VERSION", "next")
    assert len(standings.stale_tracks(tiny)) == 3
