"""Scoring in short transactions: the inputs are read once, the computation holds no transaction
(other writers go on), and the write re-checks the lease, so a worker that lost it writes nothing."""

from __future__ import annotations

from collections import Counter
from datetime import timedelta
from typing import Any

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.accounts.service import create_user
from app.benchmarks import service as benchmarks
from app.benchmarks.naming import session_to_filename
from app.core.db import Database
from app.core.settings import Settings
from app.models import AggregateResult, SessionResult, Submission, SubmissionStatus, utcnow
from app.scoring import placerec
from app.submissions import lifecycle, scoring
from tests.service_helpers import (
    TEST_SESSIONS,
    estimate_text,
    make_user,
    submit,
    trajectory_archive,
    zip_archive,
)

SETTINGS = Settings(lease_s=60.0)


def _results(db: Session, submission_id: int) -> tuple[int, int]:
    sessions = db.scalar(select(func.count()).where(SessionResult.submission_id == submission_id))
    aggregates = db.scalar(select(func.count()).where(AggregateResult.submission_id == submission_id))
    return int(sessions or 0), int(aggregates or 0)


def test_a_worker_that_lost_its_lease_while_computing_writes_nothing(tiny: Session) -> None:
    db = tiny
    sub = submit(db, make_user(db), trajectory_archive())
    t0 = utcnow()
    assert lifecycle.claim(db, sub.id, worker_id="slow", now=t0, settings=SETTINGS) is None
    inputs = scoring.load_inputs(db, sub.id, worker_id="slow", settings=SETTINGS)
    db.commit()
    computed = scoring.compute_scores(inputs)
    assert computed.rejected is None and len(computed.sessions) == 2

    # Meanwhile the lease expired: the sweeper re-queued the submission and another worker took it.
    row = db.get(Submission, sub.id)
    assert row is not None
    lifecycle.requeue(db, row, t0 + timedelta(seconds=61))
    assert (
        lifecycle.claim(db, sub.id, worker_id="fast", now=t0 + timedelta(seconds=62), settings=SETTINGS)
        is None
    )
    db.commit()

    lost = scoring.write_scores(db, inputs, computed)
    db.commit()
    assert (lost.action, lost.status) == ("lease-lost", SubmissionStatus.RUNNING)
    assert _results(db, sub.id) == (0, 0)

    done = scoring.score_submission(db, sub.id, worker_id="fast", settings=SETTINGS)
    db.commit()
    assert done.action == "scored" and _results(db, sub.id) == (2, 1)
    # The late worker's results, written again, are still refused: exactly one result set.
    assert scoring.write_scores(db, inputs, computed).action == "lease-lost"
    db.commit()
    assert _results(db, sub.id) == (2, 1)


def test_a_withdrawn_submission_gets_no_results_from_a_worker_that_was_computing(tiny: Session) -> None:
    db = tiny
    user = make_user(db)
    sub = submit(db, user, trajectory_archive())
    assert lifecycle.claim(db, sub.id, worker_id="w1", now=utcnow(), settings=SETTINGS) is None
    inputs = scoring.load_inputs(db, sub.id, worker_id="w1", settings=SETTINGS)
    row = db.get(Submission, sub.id)
    assert row is not None
    lifecycle.withdraw(db, row, utcnow())
    db.commit()
    outcome = scoring.write_scores(db, inputs, scoring.compute_scores(inputs))
    db.commit()
    assert (outcome.action, outcome.status) == ("lease-lost", SubmissionStatus.CANCELLED)
    assert _results(db, sub.id) == (0, 0)


def test_place_recognition_reads_each_session_input_once_and_computes_recall_once(
    tiny: Session, monkeypatch: pytest.MonkeyPatch
) -> None:
    db = tiny
    calls: Counter[str] = Counter()

    def counting(name: str, function: Any) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            calls[name] += 1
            return function(*args, **kwargs)

        return wrapper

    for name in ("load_image_timestamps", "load_groundtruth", "load_odometry"):
        monkeypatch.setattr(benchmarks, name, counting(name, getattr(benchmarks, name)))
    monkeypatch.setattr(placerec, "absolute_recall", counting("absolute_recall", placerec.absolute_recall))
    files = {
        session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::20])
        for i, name in enumerate(TEST_SESSIONS)
    }
    sub = submit(db, make_user(db), zip_archive(files), track="place-recognition")
    outcome = scoring.score_submission(db, sub.id, worker_id="w1")
    db.commit()
    assert outcome.action == "scored", outcome.error
    sessions = len(TEST_SESSIONS)
    assert calls["load_image_timestamps"] == sessions  # was 2 per session (the check, the scorer)
    assert calls["load_groundtruth"] == sessions and calls["load_odometry"] == 0
    assert calls["absolute_recall"] == sessions  # was 2 per session (paper and strict mode)
    aggregate = db.scalars(select(AggregateResult)).one()
    # Strict mode shares the one recall: its pooled figures carry the same counts.
    assert aggregate.metrics["pooled_strict"]["recall"] == aggregate.metrics["pooled"]["recall"] is not None


def test_the_worker_holds_no_connection_while_computing_so_other_writers_go_on(
    tiny: Session, db_url: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    db = tiny
    sub = submit(db, make_user(db), trajectory_archive())
    database = Database(db_url, busy_timeout_s=0.5)
    other = Database(db_url, busy_timeout_s=0.5)
    seen: dict[str, Any] = {}
    compute = scoring.compute_scores

    def compute_while_writing(inputs: scoring.ScoringInputs) -> scoring.ComputedScores:
        seen["checked_out"] = database.engine.pool.checkedout()  # type: ignore[attr-defined]
        # Another writer (a CLI `user create`) while the scores are being computed: it gets the
        # lock at once, as nothing of the scoring run holds a transaction now.
        with other.session(write=True) as writer:
            create_user(writer, "bob", "bob@example.org", "password-123")
        return compute(inputs)

    monkeypatch.setattr(scoring, "compute_scores", compute_while_writing)
    try:
        with database.session(write=True) as claim:
            assert scoring.claim_submission(claim, sub.id, worker_id="w1", settings=SETTINGS) is None
        outcome = scoring.score_claimed(database, sub.id, worker_id="w1", settings=SETTINGS)
    finally:
        database.dispose()
        other.dispose()
    assert outcome.action == "scored" and seen["checked_out"] == 0
    db.commit()
    assert _results(db, sub.id) == (2, 1)
