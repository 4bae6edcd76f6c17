"""Benchmark facts, health, tokens, OpenAPI and the error contract; no response leaks ground truth."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi import FastAPI
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.benchmarks.naming import session_to_filename
from app.core.deps import SessionDep, TasksDep
from app.core.errors import Conflict
from app.models import User, utcnow
from app.submissions.scoring import score_submission
from tests.service_helpers import (
    ALL_SESSIONS,
    TEST_SESSIONS,
    estimate_text,
    groundtruth,
    load_tiny,
    make_user,
    queued_tasks,
    token_for,
    trajectory_archive,
    upload,
    zip_archive,
)


@pytest.fixture
def loaded(db: Session, tmp_path: Path) -> Session:
    load_tiny(db, tmp_path / "bench")
    return db


def test_health_reports_database_broker_and_workers(client: Any) -> None:
    response = client.get("/api/v1/health")
    assert response.status_code == 200
    assert response.json() == {"database": "ok", "broker": "ok", "workers": 0}


def test_health_is_503_when_the_database_is_unreachable(api_settings: Any) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app

    broken = api_settings.model_copy(
        update={
            "database_url": "postgresql://postgres@127.0.0.1:1/none",
            "broker_url": "redis://127.0.0.1:1/0",
        }
    )
    with TestClient(create_app(broken)) as client:
        response = client.get("/api/v1/health")
        assert response.status_code == 503
        body = response.json()
        assert body["database"].startswith("error: ") and body["broker"].startswith("error: ")
        assert body["workers"] == 0
        down = client.get("/api/v1/benchmark")
        assert down.status_code == 503 and down.json()["error"] == "unavailable"
        assert down.headers["Retry-After"] == "5"


def test_benchmark_facts_list_sessions_tracks_and_rules(client: Any, loaded: Session) -> None:
    body = client.get("/api/v1/benchmark").json()
    assert (body["name"], body["version"], body["gt_version"]) == ("tiny", "1", 1)
    assert [s["name"] for s in body["sessions"]] == list(ALL_SESSIONS)
    assert [s["groundtruth_public"] for s in body["sessions"]] == [True, False, False]
    tracks = {t["name"]: t for t in body["tracks"]}
    assert tracks["odometry"]["sessions"] == list(TEST_SESSIONS)
    assert tracks["odometry"]["protocol"]["alignment"] == "posyaw"
    assert tracks["place-recognition"]["pairs"] == [[ALL_SESSIONS[0], s] for s in TEST_SESSIONS]
    assert tracks["mapping"]["rules"]["max_per_day"] == 50 and tracks["mapping"]["higher_is_better"] is False


def test_no_benchmark_loaded_is_a_404_with_instructions(client: Any) -> None:
    response = client.get("/api/v1/benchmark")
    assert response.status_code == 404
    assert response.json() == {
        "error": "no_benchmark",
        "detail": "no benchmark is loaded yet (host: `drivebench dataset load BENCH`)",
    }


def _floats(value: Any) -> list[float]:
    if isinstance(value, dict):
        return [f for v in value.values() for f in _floats(v)]
    if isinstance(value, list):
        return [f for v in value for f in _floats(v)]
    if isinstance(value, float):
        return [value]
    return []


def test_no_api_response_contains_a_hidden_ground_truth_value(client: Any, loaded: Session) -> None:
    db = loaded
    owner = make_user(db, "owner")
    headers = token_for(db, owner)
    localizations = zip_archive(
        {
            session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::10])
            for i, name in enumerate(TEST_SESSIONS)
        }
    )
    ids = [
        upload(client, headers, trajectory_archive(), track="odometry").json()["id"],
        upload(client, headers, trajectory_archive(), track="mapping").json()["id"],
        upload(client, headers, localizations, track="place-recognition").json()["id"],
    ]
    for sub_id in ids:
        assert score_submission(db, sub_id, worker_id="w").action == "scored"
        db.commit()
        client.post(f"/api/v1/submissions/{sub_id}/publish", headers=headers)
    responses = [
        client.get("/api/v1/benchmark"),
        *(client.get(f"/api/v1/leaderboards/{t}") for t in ("odometry", "mapping", "place-recognition")),
        *(client.get(f"/api/v1/submissions/{i}", headers=headers) for i in ids),
        *(client.get(f"/api/v1/submissions/{i}") for i in ids),
        client.get("/api/v1/submissions", headers=headers),
        client.get("/api/v1/methods", headers=headers),
        client.get("/api/v1/tracks/odometry/quota", headers=headers),
    ]
    assert all(r.status_code == 200 for r in responses), [r.text for r in responses if r.status_code != 200]
    hidden = set()
    for index in (1, 2):  # the test sessions
        gt = groundtruth(index)
        for array in (gt.positions, gt.quat_xyzw):
            hidden.update(float(v) for v in np.asarray(array).ravel() if abs(v) > 1e-6 and v != round(v, 3))
    assert len(hidden) > 1000
    seen = {f for r in responses for f in _floats(r.json())}
    assert len(seen) > 100  # the responses really carry numbers (results of both tracks)
    assert seen & hidden == set()
    text = "".join(r.text for r in responses)
    assert not any(repr(v) in text for v in list(hidden)[:200])


def test_token_lifecycle_create_with_password_list_revoke(client: Any, loaded: Session) -> None:
    make_user(loaded, "carol")
    created = client.post(
        "/api/v1/tokens", json={"name": "laptop", "login": "carol@example.org", "password": "password-123"}
    )
    assert created.status_code == 201
    token = created.json()["token"]
    auth = {"Authorization": f"Bearer {token}"}
    assert client.get("/api/v1/me", headers=auth).json()["name"] == "carol"
    listed = client.get("/api/v1/tokens", headers=auth).json()
    assert [t["name"] for t in listed] == ["laptop"] and "token" not in listed[0]
    assert "token_hash" not in listed[0]
    wrong = client.post("/api/v1/tokens", json={"name": "x", "login": "carol", "password": "nope-nope"})
    assert wrong.status_code == 401 and wrong.json()["error"] == "invalid_credentials"
    revoked = client.delete(f"/api/v1/tokens/{listed[0]['id']}", headers=auth)
    assert revoked.status_code == 200 and revoked.json()["revoked_at"] is not None
    after = client.get("/api/v1/me", headers=auth)
    assert after.status_code == 401 and "was revoked" in after.json()["detail"]


def test_expired_tokens_are_refused(client: Any, loaded: Session) -> None:
    from datetime import timedelta

    from app.accounts.service import create_token
    from app.models import utcnow

    user = make_user(loaded, "dave")
    old = create_token(loaded, user, "old", lifetime_days=1, now=utcnow() - timedelta(days=2))
    loaded.commit()
    response = client.get("/api/v1/me", headers={"Authorization": f"Bearer {old.plaintext}"})
    assert response.status_code == 401 and "expired on" in response.json()["detail"]


def test_openapi_docs_are_served(client: Any) -> None:
    assert client.get("/api/docs").status_code == 200
    paths = client.get("/api/openapi.json").json()["paths"]
    for path in (
        "/api/v1/submissions",
        "/api/v1/submissions/{submission_id}",
        "/api/v1/submissions/{submission_id}/publish",
        "/api/v1/submissions/{submission_id}/unpublish",
        "/api/v1/leaderboards/{track}",
        "/api/v1/benchmark",
        "/api/v1/health",
        "/api/v1/tokens",
        "/api/v1/methods",
    ):
        assert path in paths


def test_unknown_routes_and_methods_are_json_errors(client: Any) -> None:
    missing = client.get("/api/v1/nothing-here")
    assert missing.status_code == 404 and missing.json() == {"error": "not_found", "detail": "Not Found"}
    wrong = client.delete("/api/v1/benchmark")
    assert wrong.status_code == 405 and wrong.json()["error"] == "method_not_allowed"
    bad_id = client.get("/api/v1/submissions/abc")
    assert bad_id.status_code == 422 and bad_id.json()["error"] == "invalid_request"


def test_a_real_bug_is_a_generic_logged_500_without_a_stack_trace(
    client: Any, caplog: pytest.LogCaptureFixture
) -> None:
    app: FastAPI = client.app

    @app.get("/api/v1/boom")
    def boom() -> None:
        raise RuntimeError("secret internals")

    response = client.get("/api/v1/boom")
    assert response.status_code == 500
    body = response.json()
    assert body["error"] == "internal_error" and "secret" not in body["detail"]
    assert "reference" in body["detail"]
    assert any("internal error" in r.message for r in caplog.records)


def test_tasks_are_published_only_after_the_request_commits(
    client: Any, loaded: Session, broker: Any
) -> None:
    app: FastAPI = client.app

    @app.post("/api/v1/test-task/{outcome}")
    def buffered(outcome: str, db: SessionDep, tasks: TasksDep) -> dict[str, str]:
        db.add(User(name=f"u-{outcome}", email=f"{outcome}@x.org", password_hash="h", created_at=utcnow()))
        tasks.score_submission(41 if outcome == "ok" else 42)
        if outcome == "refused":
            raise Conflict("refused after buffering")
        if outcome == "commit-fails":
            db.add(User(name="u-ok", email="dup@x.org", password_hash="h", created_at=utcnow()))
        return {"outcome": outcome}

    assert client.post("/api/v1/test-task/ok").status_code == 200
    assert client.post("/api/v1/test-task/refused").status_code == 409
    failed_commit = client.post("/api/v1/test-task/commit-fails")  # duplicate user name at commit
    assert failed_commit.status_code == 409 and failed_commit.json()["error"] == "conflict"
    assert queued_tasks(broker) == [("scoring.score_submission", [41])]
    loaded.rollback()
    assert sorted(loaded.scalars(select(User.name)).all()) == ["u-ok"]
