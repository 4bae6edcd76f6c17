"""The status figures' median time from upload to score: one statement, the same number on SQLite
and PostgreSQL, over the last 24 h and over the last 100 scored, first scorings only."""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import Engine, event
from sqlalchemy.orm import Session

from app.core.queue import TaskBuffer
from app.models import Submission, utcnow
from app.submissions.repository import SubmissionRepository
from app.submissions.scoring import score_submission
from app.submissions.service import request_rescore
from app.submissions.views import queue_status
from tests.service_helpers import load_tiny, make_user, submit, trajectory_archive


@pytest.fixture
def scored_at(db: Session, tmp_path: Path) -> Any:
    """`make(waited_s, finished_ago)`: a scored submission uploaded `waited_s` before it finished,
    `finished_ago` before now."""
    load_tiny(db, tmp_path / "bench")
    user = make_user(db, "alice")
    now = utcnow()

    def make(waited_s: float, finished_ago: timedelta) -> Submission:
        sub = submit(db, user, trajectory_archive(), method=f"m{waited_s}")
        assert score_submission(db, sub.id, worker_id="w").action == "scored"
        row = db.get(Submission, sub.id)
        assert row is not None
        row.finished_at = now - finished_ago
        row.created_at = row.finished_at - timedelta(seconds=waited_s)
        db.commit()
        return row

    make.now = now  # type: ignore[attr-defined]
    return make


def test_no_scored_submission_means_no_median(db: Session, tmp_path: Path) -> None:
    load_tiny(db, tmp_path / "bench")
    assert SubmissionRepository(db).upload_to_score_medians(utcnow() - timedelta(days=1), 100) == (
        None,
        0,
        None,
        0,
    )


def test_medians_over_the_day_and_the_last_n_on_both_backends(db: Session, scored_at: Any) -> None:
    # Inside the day: 2.5 s, 4 s, 10 s, 30 s (even count: the mean of 4 and 10 = 7).
    for waited, ago in ((10.0, 1), (2.5, 2), (30.0, 3), (4.0, 5)):
        scored_at(waited, timedelta(hours=ago))
    # Older than a day: 1000 s and 2000 s count only for the last-N figure.
    scored_at(1000.0, timedelta(days=2))
    scored_at(2000.0, timedelta(days=3))
    repo = SubmissionRepository(db)
    day, n_day, last, n_last = repo.upload_to_score_medians(scored_at.now - timedelta(hours=24), 100)
    assert (n_day, n_last) == (4, 6)
    assert day == pytest.approx(7.0, abs=1e-3)
    assert last == pytest.approx(20.0, abs=1e-3)  # sorted 2.5 4 10 30 1000 2000: mean of 10 and 30
    # The last 5 (by finish time) drop the oldest (2000 s): odd count, the middle value, 10 s.
    _, _, last5, n5 = repo.upload_to_score_medians(scored_at.now - timedelta(hours=24), 5)
    assert (last5, n5) == (pytest.approx(10.0, abs=1e-3), 5)
    view = queue_status(db, now=scored_at.now)
    assert (view.median_upload_to_score_s_last_day, view.scored_last_day) == (pytest.approx(7.0, abs=1e-3), 4)
    assert (view.median_upload_to_score_s_last_100, view.scored_last_100) == (
        pytest.approx(20.0, abs=1e-3),
        6,
    )


def test_a_rescored_submission_is_left_out_and_it_takes_one_statement(db: Session, scored_at: Any) -> None:
    kept = scored_at(3.0, timedelta(hours=1))
    rescored = scored_at(5.0, timedelta(hours=2))
    request_rescore(db, TaskBuffer(), submission_id=rescored.id, force=True)
    db.commit()
    assert score_submission(db, rescored.id, worker_id="w").action == "scored"
    db.commit()
    statements = 0

    def count(_conn: Any, _cursor: Any, statement: str, *_: Any) -> None:
        nonlocal statements
        statements += not statement.startswith("BEGIN")  # SQLite's explicit transaction start

    event.listen(Engine, "before_cursor_execute", count)
    try:
        medians = SubmissionRepository(db).upload_to_score_medians(utcnow() - timedelta(hours=24), 100)
    finally:
        event.remove(Engine, "before_cursor_execute", count)
    assert statements == 1
    assert medians == (pytest.approx(3.0, abs=1e-3), 1, pytest.approx(3.0, abs=1e-3), 1)
    assert kept.id != rescored.id
