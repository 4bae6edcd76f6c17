"""Re-scoring never blanks the leaderboard (DESIGN §6): an entry being re-scored keeps its latest
results, says which versions they are for, and switches when the new ones land; the order stays
complete first, then the value, ties to the earlier upload (a re-score does not move that date)."""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path

from sqlalchemy.orm import Session

from app.benchmarks.naming import session_to_filename
from app.core.queue import TaskBuffer
from app.core.settings import Settings
from app.leaderboard.service import leaderboard, session_leaderboard
from app.models import SubmissionStatus, utcnow
from app.scoring import SCORER_VERSION
from app.submissions.scoring import claim_submission, score_submission
from app.submissions.service import request_rescore, withdraw
from tests.service_helpers import (
    TEST_SESSIONS,
    estimate_text,
    load_tiny,
    make_user,
    submit,
    trajectory_archive,
    zip_archive,
)


def _scored(db: Session, user: object, content: bytes, method: str) -> int:
    sub = submit(db, user, content, method=method)
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    sub.published = True
    db.commit()
    return int(sub.id)


def _incomplete_archive() -> bytes:
    shifted = "\n".join(
        f"{float(p[0]) + 500.0!r} {' '.join(p[1:])}"
        for p in (line.split() for line in estimate_text(2).splitlines())
    )
    return zip_archive(
        {
            session_to_filename(TEST_SESSIONS[0]): estimate_text(1, scale=1.0001),
            session_to_filename(TEST_SESSIONS[1]): shifted,
        }
    )


def _rows(board: dict[str, object]) -> list[tuple[object, ...]]:
    entries = board["entries"]
    assert isinstance(entries, list)
    return [
        (e["rank"], e["submission_id"], e["status"], e["gt_version"], e["current_versions"], e["rescoring"])
        for e in entries
    ]


def test_forced_rescore_keeps_every_entry_ranked_on_its_last_results_until_the_new_ones_land(
    tiny: Session, tmp_path: Path
) -> None:
    db = tiny
    alice, bob = make_user(db, "alice"), make_user(db, "bob")
    early = _scored(db, alice, trajectory_archive(scale=1.01), "early")
    late = _scored(db, bob, trajectory_archive(scale=1.01), "late")  # same numbers, uploaded later
    worse = _scored(db, alice, trajectory_archive(scale=1.05), "worse")
    incomplete = _scored(db, bob, _incomplete_archive(), "incomplete")
    before = leaderboard(db, "odometry")
    v1_values = {e["submission_id"]: e["rank_value"] for e in before["entries"]}
    assert _rows(before) == [
        (1, early, "scored", 1, True, False),
        (2, late, "scored", 1, True, False),
        (3, worse, "scored", 1, True, False),
        (4, incomplete, "scored", 1, True, False),
    ]

    load_tiny(db, tmp_path / "bench2", gt_phase=0.02)  # ground truth version 2
    tasks = TaskBuffer()
    assert request_rescore(db, tasks, track="odometry", force=True) == [early, late, worse, incomplete]
    db.commit()
    assert claim_submission(db, worse, worker_id="w2") is None  # one of them is running
    db.commit()
    during = leaderboard(db, "odometry")
    assert (during["gt_version"], during["scorer_version"]) == (2, SCORER_VERSION)
    assert _rows(during) == [
        (1, early, "queued", 1, False, True),
        (2, late, "queued", 1, False, True),
        (3, worse, "running", 1, False, True),
        (4, incomplete, "queued", 1, False, True),
    ]
    assert {e["submission_id"]: e["rank_value"] for e in during["entries"]} == v1_values
    assert all(e["scorer_version"] == SCORER_VERSION for e in during["entries"])
    # The per-session board ranks each entry on the session results of the same versions.
    per_session = session_leaderboard(db, "odometry", TEST_SESSIONS[0])
    assert sorted((e["submission_id"], e["complete"], e["error"]) for e in per_session["entries"]) == [
        (early, True, None),
        (late, True, None),
        (worse, True, None),
        (incomplete, True, None),  # its bad session is the other one
    ]

    # The later upload is re-scored first: it switches to version 2, the others stay on version 1.
    assert score_submission(db, late, worker_id="w1").action == "scored"
    db.commit()
    mixed = {e["submission_id"]: e for e in leaderboard(db, "odometry")["entries"]}
    assert (mixed[late]["gt_version"], mixed[late]["current_versions"], mixed[late]["rescoring"]) == (
        2,
        True,
        False,
    )
    assert mixed[late]["rank_value"] != v1_values[late]
    assert mixed[early]["gt_version"] == 1 and mixed[early]["rank_value"] == v1_values[early]

    # Once every new result landed, ties still go to the earlier upload although it was re-scored last.
    for sub_id, worker in ((incomplete, "w1"), (worse, "w2"), (early, "w1")):
        assert score_submission(db, sub_id, worker_id=worker).action == "scored"
        db.commit()
    after = leaderboard(db, "odometry")
    assert _rows(after) == [
        (1, early, "scored", 2, True, False),
        (2, late, "scored", 2, True, False),
        (3, worse, "scored", 2, True, False),
        (4, incomplete, "scored", 2, True, False),
    ]
    assert after["entries"][0]["rank_value"] == after["entries"][1]["rank_value"]


def test_an_entry_whose_rescore_fails_keeps_its_results_and_a_withdrawn_one_leaves(tiny: Session) -> None:
    db = tiny
    user = make_user(db)
    kept = _scored(db, user, trajectory_archive(scale=1.01), "kept")
    gone = _scored(db, user, trajectory_archive(scale=1.02), "gone")
    assert request_rescore(db, TaskBuffer(), force=True) == [kept, gone]
    db.commit()
    # A system fault: the worker dies, its lease expires, the next claim finds no attempts left.
    settings = Settings(max_attempts=1, lease_s=60)
    t0 = utcnow()
    assert claim_submission(db, kept, worker_id="dead", now=t0, settings=settings) is None
    db.commit()
    failed = claim_submission(db, kept, worker_id="w", now=t0 + timedelta(seconds=61), settings=settings)
    db.commit()
    assert failed is not None and failed.status == SubmissionStatus.FAILED
    withdraw(db, gone, user)  # cancelled while queued: the owner took it back
    db.commit()
    board = leaderboard(db, "odometry")
    assert _rows(board) == [(1, kept, "failed", 1, True, False)]
