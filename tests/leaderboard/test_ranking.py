"""Ranking (DESIGN §5): complete before incomplete, ranking metric in its direction, ties to the
earlier submission; only published, current-version results appear."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

from sqlalchemy import update
from sqlalchemy.orm import Session

from app.benchmarks.naming import session_to_filename
from app.leaderboard.service import leaderboard
from app.models import Submission
from app.scoring import SCORER_VERSION
from app.submissions.scoring import score_submission
from app.submissions.standings import ordering
from tests.service_helpers import (
    TEST_SESSIONS,
    estimate_text,
    load_tiny,
    make_user,
    submit,
    trajectory_archive,
    zip_archive,
)


def _scored(db: Session, user: object, content: bytes, method: str, track: str = "odometry") -> int:
    sub = submit(db, user, content, method=method, track=track)
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    sub.published = True
    db.commit()
    return int(sub.id)


def sort_key(
    complete: bool, value: float | None, higher_is_better: bool, created_at: datetime, submission_id: int
) -> tuple[object, ...]:
    """The read model's row order (`ix_leaderboard_entries_order`): incomplete, missing, sort_value,
    created_at, submission_id, all ascending."""
    order = ordering(value, higher_is_better)
    return (not complete, order.missing, order.sort_value, created_at, submission_id)


def test_sort_key_orders_complete_then_value_then_missing_then_time() -> None:
    t = datetime(2026, 1, 1, tzinfo=UTC)
    rows = [
        ("incomplete-best", sort_key(False, 0.1, False, t, 1)),
        ("no-value", sort_key(True, None, False, t, 2)),
        ("worse", sort_key(True, 2.0, False, t, 3)),
        ("better-later", sort_key(True, 1.0, False, t + timedelta(seconds=1), 4)),
        ("better-earlier", sort_key(True, 1.0, False, t, 5)),
    ]
    assert [name for name, _ in sorted(rows, key=lambda r: r[1])] == [
        "better-earlier",
        "better-later",
        "worse",
        "no-value",
        "incomplete-best",
    ]
    assert sort_key(True, 5.0, True, t, 1) < sort_key(True, 4.0, True, t, 2)  # higher is better


def test_odometry_ranking_by_pooled_drift_with_incomplete_last_and_ties_to_the_earlier(tiny: Session) -> None:
    db = tiny
    alice, bob = make_user(db, "alice"), make_user(db, "bob")
    worse = _scored(db, alice, trajectory_archive(scale=1.05), "worse")
    better = _scored(db, bob, trajectory_archive(scale=1.01), "better")
    twin = _scored(db, alice, trajectory_archive(scale=1.01), "twin")
    shifted = "\n".join(
        f"{float(p[0]) + 500.0!r} {' '.join(p[1:])}"
        for p in (line.split() for line in estimate_text(2).splitlines())
    )
    incomplete = _scored(
        db,
        bob,
        zip_archive(
            {
                session_to_filename(TEST_SESSIONS[0]): estimate_text(1, scale=1.0001),
                session_to_filename(TEST_SESSIONS[1]): shifted,
            }
        ),
        "incomplete",
    )
    board = leaderboard(db, "odometry")
    assert board["rank_by"] == "t_err_pct" and board["higher_is_better"] is False
    order = [(e["rank"], e["submission_id"], e["complete"]) for e in board["entries"]]
    assert order == [(1, better, True), (2, twin, True), (3, worse, True), (4, incomplete, False)]
    values = [e["metrics"]["t_err_pct"] for e in board["entries"]]
    assert values[0] == values[1] < values[2]
    assert values[3] < values[0]  # better number, still below: it is incomplete
    columns = {c["key"]: c["higher_is_better"] for c in board["columns"]}
    assert columns["t_err_pct"] is False and columns["coverage"] is True


def test_mapping_ranks_by_mean_ate_and_place_recognition_by_pooled_ntp_per_metre(tiny: Session) -> None:
    db = tiny
    user = make_user(db)
    coarse = _scored(db, user, trajectory_archive(scale=1.08), "coarse", track="mapping")
    fine = _scored(db, user, trajectory_archive(scale=1.02), "fine", track="mapping")
    board = leaderboard(db, "mapping")
    assert [e["submission_id"] for e in board["entries"]] == [fine, coarse]
    assert board["entries"][0]["metrics"]["ate_rmse_m"] < board["entries"][1]["metrics"]["ate_rmse_m"]

    def localizations(every: int) -> bytes:
        return zip_archive(
            {
                session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::every])
                for i, name in enumerate(TEST_SESSIONS)
            }
        )

    sparse = _scored(db, user, localizations(40), "sparse", track="place-recognition")
    dense = _scored(db, user, localizations(10), "dense", track="place-recognition")
    board = leaderboard(db, "place-recognition")
    assert board["higher_is_better"] is True
    assert [e["submission_id"] for e in board["entries"]] == [dense, sparse]
    assert board["entries"][0]["metrics"]["n_p"] == 40 and board["entries"][1]["metrics"]["n_p"] == 10


def test_only_published_visible_unexpired_entries_are_ranked_on_their_latest_results(
    tiny: Session, tmp_path: Path
) -> None:
    db = tiny
    user = make_user(db)
    shown = _scored(db, user, trajectory_archive(), "shown")
    hidden = _scored(db, user, trajectory_archive(), "hidden")
    private = _scored(db, user, trajectory_archive(), "private")
    expired = _scored(db, user, trajectory_archive(), "expired")
    db.execute(update(Submission).where(Submission.id == hidden).values(hidden=True))
    db.execute(update(Submission).where(Submission.id == private).values(published=False))
    past = datetime.now(UTC) - timedelta(seconds=1)
    db.execute(update(Submission).where(Submission.id == expired).values(anonymous=True, expires_at=past))
    db.commit()
    assert [e["submission_id"] for e in leaderboard(db, "odometry")["entries"]] == [shown]
    mine = leaderboard(db, "odometry", viewer=user, include_mine=True)
    assert [e["submission_id"] for e in mine["entries"]] == [shown, private]
    load_tiny(db, tmp_path / "bench2", gt_phase=0.01)  # new ground truth: nothing current yet
    board = leaderboard(db, "odometry")
    assert board["gt_version"] == 2
    # Still ranked, on the version-1 numbers, and the entry says so.
    assert [
        (e["submission_id"], e["gt_version"], e["scorer_version"], e["current_versions"], e["rescoring"])
        for e in board["entries"]
    ] == [(shown, 1, SCORER_VERSION, False, False)]
