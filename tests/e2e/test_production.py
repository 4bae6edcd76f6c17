"""Production topology, end to end: PostgreSQL + Redis + a uvicorn API + two Celery worker processes.

Twenty submissions are uploaded concurrently through the REST API; each must be scored exactly once
(one claim, one set of results) and the leaderboard must rank them as their errors dictate.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.core.db import Database
from app.models import AggregateResult, SessionResult, Submission
from tests.e2e.stack import Stack, prepare_database, service_env, submit, wait_terminal
from tests.service_helpers import TEST_SESSIONS, trajectory_archive

pytestmark = [pytest.mark.services, pytest.mark.timeout(300)]

N_SUBMISSIONS = 20


def _scale(index: int) -> float:
    """Submission i over-estimates every distance by (i+1) ‰: a larger i drifts more."""
    return 1.0 + 0.001 * (index + 1)


def _count_by_submission(db: Session, model: type[AggregateResult] | type[SessionResult]) -> dict[int, int]:
    query = select(model.submission_id, func.count()).group_by(model.submission_id)
    return {int(k): int(v) for k, v in db.execute(query).all()}


def test_twenty_concurrent_submissions_are_each_scored_once_by_two_workers(
    tmp_path: Path, pg_url: str, redis_broker: str
) -> None:
    token = prepare_database(pg_url, tmp_path / "bench")
    stack = Stack(env=service_env(pg_url, redis_broker, tmp_path / "data"), log_dir=tmp_path / "logs")
    try:
        stack.start_worker("w1@e2e")
        stack.start_worker("w2@e2e")
        stack.start_api()
        health = stack.health()
        assert (health["database"], health["broker"], health["workers"]) == ("ok", "ok", 2)

        archives = [trajectory_archive(scale=_scale(i)) for i in range(N_SUBMISSIONS)]
        created: dict[int, dict[str, Any]] = {}
        errors: list[BaseException] = []
        start = threading.Barrier(N_SUBMISSIONS)

        def upload(index: int) -> None:
            try:
                start.wait(timeout=30)
                created[index] = submit(
                    stack.url, token, archives[index], track="odometry", method=f"method-{index:02d}"
                )
            except BaseException as exc:
                errors.append(exc)

        threads = [threading.Thread(target=upload, args=(i,)) for i in range(N_SUBMISSIONS)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=120)
        assert errors == []
        assert len(created) == N_SUBMISSIONS
        ids = [int(created[i]["id"]) for i in range(N_SUBMISSIONS)]
        assert len(set(ids)) == N_SUBMISSIONS

        final = wait_terminal(stack.url, token, ids, timeout_s=180)
        assert {body["status"] for body in final.values()} == {"scored"}, {
            i: (b["status"], b.get("error")) for i, b in final.items() if b["status"] != "scored"
        }
        for body in final.values():
            assert set(body["results"]["sessions"]) == set(TEST_SESSIONS)

        # Exactly once: one claim each, one aggregate and one row per session, work spread over both.
        database = Database(pg_url)
        try:
            with database.session() as db:
                rows = db.execute(select(Submission.id, Submission.attempts, Submission.worker_id)).all()
                aggregates = _count_by_submission(db, AggregateResult)
                per_session = _count_by_submission(db, SessionResult)
                rank_query = select(AggregateResult.submission_id, AggregateResult.rank_value)
                rank_values = {int(k): v for k, v in db.execute(rank_query).all()}
        finally:
            database.dispose()
        assert sorted(r.id for r in rows) == sorted(ids)
        assert {r.id: r.attempts for r in rows} == dict.fromkeys(ids, 1)
        assert aggregates == dict.fromkeys(ids, 1)
        assert per_session == dict.fromkeys(ids, len(TEST_SESSIONS))
        nodes = {str(r.worker_id).split("/")[0] for r in rows}
        assert nodes == {"w1@e2e", "w2@e2e"}, nodes

        # Publish all; the public leaderboard ranks by pooled drift, lower first.
        for submission_id in ids:
            response = httpx.post(
                f"{stack.url}/api/v1/submissions/{submission_id}/publish",
                headers={"Authorization": f"Bearer {token}"},
                timeout=30,
            )
            assert response.status_code == 200, response.text
        board = httpx.get(f"{stack.url}/api/v1/leaderboards/odometry", timeout=30).json()
        entries = board["entries"]
        assert [e["rank"] for e in entries] == list(range(1, N_SUBMISSIONS + 1))
        assert all(e["complete"] for e in entries)
        expected_order = sorted(ids, key=lambda i: (rank_values[i], i))
        assert [e["submission_id"] for e in entries] == expected_order
        # By construction the error grows with the scale error: method-00 best, method-19 worst.
        assert [e["method_name"] for e in entries] == [f"method-{i:02d}" for i in range(N_SUBMISSIONS)]
        values = [rank_values[i] for i in expected_order]
        assert values == sorted(values) and values[0] < values[-1]
    finally:
        stack.stop()
    for proc in stack.procs:
        assert proc.popen.returncode is not None, f"{proc.name} still running"
