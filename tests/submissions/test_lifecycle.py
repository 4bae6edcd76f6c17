"""The submission lifecycle: every transition sets the status and writes its rule event (both
backends), and no other module writes a submission's status (computed from the source)."""

from __future__ import annotations

import ast
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.settings import Settings
from app.models import RuleEvent, RuleEventKind, Submission, SubmissionStatus
from app.submissions import lifecycle
from tests.service_helpers import load_tiny, make_user, submit, trajectory_archive

T0 = datetime(2026, 12, 1, 12, 0, tzinfo=UTC)
SETTINGS = Settings(lease_s=60.0, max_attempts=2)
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def sub(db: Session, tmp_path: Path) -> Submission:
    load_tiny(db, tmp_path / "bench")
    return submit(db, make_user(db), trajectory_archive())


def _events(db: Session, submission: Submission) -> list[tuple[str, str]]:
    db.flush()
    rows = db.scalars(
        select(RuleEvent).where(RuleEvent.submission_id == submission.id).order_by(RuleEvent.id)
    ).all()
    return [(row.kind, row.detail) for row in rows]


def _reload(db: Session, submission: Submission) -> Submission:
    db.commit()
    row = db.get(Submission, submission.id, populate_existing=True)
    assert row is not None
    return row


def test_accept_queues_the_upload_and_writes_accepted(db: Session, sub: Submission) -> None:
    row = _reload(db, sub)
    assert row.status is SubmissionStatus.QUEUED and row.attempts == 0
    assert row.queued_at is not None and row.last_sent_at == row.queued_at
    assert _events(db, row) == [(RuleEventKind.ACCEPTED, "")]


def test_claim_renew_release_and_requeue_each_set_status_lease_and_event(
    db: Session, sub: Submission
) -> None:
    assert lifecycle.claim(db, sub.id, worker_id="w1", now=T0, settings=SETTINGS) is None
    row = _reload(db, sub)
    assert (row.status, row.worker_id, row.attempts) == (SubmissionStatus.RUNNING, "w1", 1)
    assert row.lease_expires_at == T0 + timedelta(seconds=60)
    assert _events(db, row)[-1] == (RuleEventKind.CLAIMED, "attempt 1 by w1")

    busy = lifecycle.claim(db, sub.id, worker_id="w2", now=T0 + timedelta(seconds=1), settings=SETTINGS)
    assert busy is not None and (busy.action, busy.error) == ("busy", "running on w1")

    later = T0 + timedelta(seconds=30)
    assert lifecycle.renew_lease(db, sub.id, "w1", later, SETTINGS) is True
    assert lifecycle.renew_lease(db, sub.id, "w2", later, SETTINGS) is False
    row = _reload(db, sub)
    assert row.lease_expires_at == later + timedelta(seconds=60)
    assert _events(db, row)[-1][0] == RuleEventKind.CLAIMED  # a renewal is not a transition

    assert lifecycle.release_lease(db, sub.id, "w2", later) is False
    assert lifecycle.release_lease(db, sub.id, "w1", later) is True
    row = _reload(db, sub)
    assert row.status is SubmissionStatus.RUNNING and row.lease_expires_at == later
    assert _events(db, row)[-1] == (RuleEventKind.LEASE_RELEASED, "by w1")

    lifecycle.requeue(db, row, later)
    row = _reload(db, sub)
    assert (row.status, row.worker_id, row.lease_expires_at) == (SubmissionStatus.QUEUED, None, None)
    assert row.queued_at == later and row.last_sent_at == later
    assert _events(db, row)[-1] == (RuleEventKind.REQUEUED, "lease of w1 expired")


def test_a_retry_of_the_same_task_takes_over_the_lease(db: Session, sub: Submission) -> None:
    first = "node/1/task-a#0"
    assert lifecycle.claim(db, sub.id, worker_id=first, now=T0, settings=SETTINGS) is None
    db.commit()
    assert lifecycle.take_over_lease(db, sub.id, "node/2/task-a#0", T0) is False  # a redelivery
    assert lifecycle.take_over_lease(db, sub.id, "node/2/task-b#1", T0) is False  # another task
    assert lifecycle.take_over_lease(db, sub.id, "node/2/task-a#1", T0) is True
    row = _reload(db, sub)
    assert row.worker_id == "node/2/task-a#1" and row.status is SubmissionStatus.RUNNING
    assert _events(db, row)[-1] == (
        RuleEventKind.LEASE_TAKEN_OVER,
        "from node/1/task-a#0 to node/2/task-a#1",
    )
    assert lifecycle.held_lease(db, sub.id, first) is None
    assert lifecycle.held_lease(db, sub.id, "node/2/task-a#1") is not None


def test_claims_beyond_max_attempts_fail_the_submission(db: Session, sub: Submission) -> None:
    for attempt in range(SETTINGS.max_attempts):
        now = T0 + timedelta(minutes=2 * attempt)
        assert lifecycle.claim(db, sub.id, worker_id=f"w{attempt}", now=now, settings=SETTINGS) is None
    outcome = lifecycle.claim(db, sub.id, worker_id="w9", now=T0 + timedelta(hours=1), settings=SETTINGS)
    assert outcome is not None and outcome.action == "failed"
    row = _reload(db, sub)
    assert row.status is SubmissionStatus.FAILED and row.lease_expires_at is None
    reason = "scoring was attempted 2 times without finishing"
    assert row.error == reason and _events(db, row)[-1] == (RuleEventKind.FAILED, reason)
    skipped = lifecycle.claim(db, sub.id, worker_id="w1", now=T0, settings=SETTINGS)
    assert skipped is not None and skipped.action == "skipped"


def test_reject_and_mark_scored_finish_the_run(db: Session, sub: Submission) -> None:
    lifecycle.claim(db, sub.id, worker_id="w1", now=T0, settings=SETTINGS)
    row = _reload(db, sub)
    lifecycle.reject(db, row, "a.txt:3: not a number", T0 + timedelta(seconds=5))
    row = _reload(db, sub)
    assert (row.status, row.error, row.lease_expires_at) == (
        SubmissionStatus.REJECTED,
        "a.txt:3: not a number",
        None,
    )
    assert row.finished_at == T0 + timedelta(seconds=5)
    assert _events(db, row)[-1] == (RuleEventKind.REJECTED, "a.txt:3: not a number")

    other = submit(db, make_user(db, "bob"), trajectory_archive())
    lifecycle.claim(db, other.id, worker_id="w1", now=T0, settings=SETTINGS)
    row = _reload(db, other)
    lifecycle.mark_scored(db, row, "1 of 2 sessions could not be scored: x", T0)
    row = _reload(db, other)
    assert (row.status, row.error, row.lease_expires_at) == (
        SubmissionStatus.SCORED,
        "1 of 2 sessions could not be scored: x",
        None,
    )
    assert _events(db, row)[-1] == (RuleEventKind.SCORED, "1 of 2 sessions could not be scored: x")
    assert lifecycle.held_lease(db, other.id, "w1") is None


def test_rescore_requeues_with_a_fresh_budget_and_withdraw_cancels_or_withdraws(
    db: Session, sub: Submission
) -> None:
    lifecycle.claim(db, sub.id, worker_id="w1", now=T0, settings=SETTINGS)
    row = _reload(db, sub)
    lifecycle.mark_scored(db, row, None, T0)
    lifecycle.request_rescore(db, row, "gt version 2, scorer x", T0 + timedelta(days=1))
    row = _reload(db, sub)
    assert (row.status, row.attempts, row.error, row.worker_id) == (SubmissionStatus.QUEUED, 0, None, None)
    assert _events(db, row)[-1] == (RuleEventKind.RESCORE, "gt version 2, scorer x")

    lifecycle.withdraw(db, row, T0 + timedelta(days=2))  # queued: cancelled
    row = _reload(db, sub)
    assert row.status is SubmissionStatus.CANCELLED and not row.published
    assert _events(db, row)[-1] == (RuleEventKind.CANCELLED, "")
    lifecycle.withdraw(db, row, T0 + timedelta(days=3))  # idempotent
    assert len([k for k, _ in _events(db, row) if k == RuleEventKind.CANCELLED]) == 1

    other = submit(db, make_user(db, "bob"), trajectory_archive())
    lifecycle.claim(db, other.id, worker_id="w1", now=T0, settings=SETTINGS)
    row = _reload(db, other)
    lifecycle.mark_scored(db, row, None, T0)
    lifecycle.withdraw(db, row, T0 + timedelta(days=2))  # finished: withdrawn
    row = _reload(db, other)
    assert row.status is SubmissionStatus.WITHDRAWN and row.withdrawn_at == T0 + timedelta(days=2)
    assert _events(db, row)[-1] == (RuleEventKind.WITHDRAWN, "")


def test_the_status_column_reads_back_as_the_enum_and_stores_its_value(db: Session, sub: Submission) -> None:
    row = _reload(db, sub)
    assert isinstance(row.status, SubmissionStatus)
    stored = db.connection().exec_driver_sql(f"SELECT status FROM submissions WHERE id = {sub.id}").scalar()
    assert stored == "queued"


# ---- only lifecycle.py writes a status -------------------------------------------------------------


def _status_writes(path: Path) -> list[str]:
    """`<file>:<line>` of every write of a `status` in the module: `x.status = ...` (also augmented
    or annotated), `setattr(x, "status", ...)`, and `status=` passed to `.values(...)` (an UPDATE or
    INSERT) or to a `Submission(...)` constructor."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = [t for target in node.targets for t in ast.walk(target)]
        elif isinstance(node, ast.AugAssign | ast.AnnAssign):
            targets = [node.target]
        if any(isinstance(t, ast.Attribute) and t.attr == "status" for t in targets):
            found.append(f"{path}:{node.lineno}")
        if isinstance(node, ast.Call):
            func = node.func
            name = (
                func.attr
                if isinstance(func, ast.Attribute)
                else func.id
                if isinstance(func, ast.Name)
                else ""
            )
            status_kw = any(k.arg == "status" for k in node.keywords)
            if status_kw and name in ("values", "Submission"):
                found.append(f"{path}:{node.lineno}")
            if name == "setattr" and len(node.args) >= 2:
                key = node.args[1]
                if isinstance(key, ast.Constant) and key.value == "status":
                    found.append(f"{path}:{node.lineno}")
    return sorted(found, key=lambda hit: int(hit.rsplit(":", 1)[1]))


def test_no_module_but_lifecycle_writes_a_submission_status() -> None:
    lifecycle_py = ROOT / "app" / "submissions" / "lifecycle.py"
    sources = sorted((ROOT / "app").rglob("*.py")) + sorted((ROOT / "worker").rglob("*.py"))
    writes = [hit for path in sources if path != lifecycle_py for hit in _status_writes(path)]
    assert writes == []
    # The check itself finds the writes lifecycle.py makes.
    assert len(_status_writes(lifecycle_py)) >= 5


def test_the_status_write_check_finds_every_form(tmp_path: Path) -> None:
    module = tmp_path / "m.py"
    module.write_text(
        "s.status = 'x'\n"
        "a.b.status: str = 'x'\n"
        "setattr(s, 'status', 'x')\n"
        "db.execute(update(Submission).values(status='x'))\n"
        "Submission(status='queued')\n"
        "s.state = 'fine'\n"
        "print(status='fine')\n"
    )
    assert _status_writes(module) == [f"{module}:{n}" for n in (1, 2, 3, 4, 5)]
