"""Limits on every request body, security headers on every response, CSV cells that never run as
formulas, and the privacy promises: only owners publish, hidden sessions never show the fitted
transform into the ground-truth frame, /status shows counts only."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.core.http_guards import CSP_HTML, CSP_OTHER, JSON_BODY_LIMIT_BYTES
from app.models import RuleEvent, SubmissionStatus
from app.submissions.scoring import score_submission
from tests.service_helpers import TEST_SESSIONS, load_tiny, make_user, token_for, trajectory_archive, upload


@pytest.fixture
def loaded(db: Session, tmp_path: Path) -> Session:
    load_tiny(db, tmp_path / "bench")
    return db


def _scored(client: Any, db: Session, headers: dict[str, str], **fields: Any) -> int:
    accepted = upload(client, headers, trajectory_archive(), **fields)
    assert accepted.status_code == 202, accepted.text
    sub_id: int = accepted.json()["id"]
    assert score_submission(db, sub_id, worker_id="w").action == "scored"
    db.commit()
    return sub_id


# ---- body limits ---------------------------------------------------------------------------------


def test_a_json_body_over_the_limit_is_413_before_it_is_read_or_any_password_is_hashed(
    client: Any, loaded: Session
) -> None:
    make_user(loaded, "alice")
    padding = "x" * (JSON_BODY_LIMIT_BYTES + 1)
    body = json.dumps({"name": "t", "login": "alice", "password": padding}).encode()
    response = client.post("/api/v1/tokens", content=body, headers={"Content-Type": "application/json"})
    assert response.status_code == 413, response.text
    assert response.json() == {
        "error": "payload_too_large",
        "detail": f"request body larger than {JSON_BODY_LIMIT_BYTES} bytes (the JSON body limit)",
    }
    # Nothing reached the login: no failure was counted for the account.
    loaded.rollback()
    assert loaded.scalar(select(func.count()).select_from(RuleEvent)) == 0


def test_a_chunked_json_body_is_cut_off_at_the_limit_while_it_streams(client: Any, loaded: Session) -> None:
    sent = 0

    def chunks() -> Iterator[bytes]:
        nonlocal sent
        yield b'{"name": "t", "login": "alice", "password": "'
        for _ in range(1000):  # 64 MB offered; the server must stop reading long before
            sent += 1
            yield b"x" * 65536
        yield b'"}'

    response = client.post("/api/v1/tokens", content=chunks(), headers={"Content-Type": "application/json"})
    assert response.status_code == 413, response.text
    assert response.json()["error"] == "payload_too_large"


def test_every_route_gets_the_json_limit_and_a_bad_content_length_is_400(client: Any) -> None:
    too_big = b"{" + b" " * JSON_BODY_LIMIT_BYTES + b"}"
    for method, url in (
        ("PATCH", "/api/v1/methods/1"),
        ("POST", "/api/v1/admin/rescore"),
        ("POST", "/api/v1/submissions/1/publish"),
        ("GET", "/api/v1/benchmark"),
    ):
        response = client.request(method, url, content=too_big, headers={"Content-Type": "application/json"})
        assert response.status_code == 413, (method, url, response.text)
    bad = client.post("/api/v1/tokens", content=b"{}", headers={"Content-Length": "1e9"})
    assert bad.status_code in (400, 413), bad.text


# ---- security headers ----------------------------------------------------------------------------


def test_every_response_carries_the_security_headers(client: Any) -> None:
    responses = {
        "json": client.get("/api/v1/health"),
        "not found": client.get("/api/v1/nothing"),
        "too large": client.post("/api/v1/tokens", content=b"x" * (JSON_BODY_LIMIT_BYTES + 1)),
        "openapi": client.get("/api/openapi.json"),
        "docs": client.get("/api/docs"),
    }
    for what, response in responses.items():
        assert response.headers["X-Content-Type-Options"] == "nosniff", what
        assert response.headers["Referrer-Policy"] == "no-referrer", what
        assert response.headers["X-Frame-Options"] == "DENY", what
        assert "frame-ancestors 'none'" in response.headers["Content-Security-Policy"], what
    assert responses["json"].headers["Content-Security-Policy"] == CSP_OTHER
    assert responses["docs"].headers["content-type"].startswith("text/html")
    assert "object-src 'none'" in responses["docs"].headers["Content-Security-Policy"]


def test_html_responses_get_the_restrictive_policy() -> None:
    from fastapi import FastAPI
    from fastapi.responses import HTMLResponse
    from fastapi.testclient import TestClient

    from app.core.http_guards import SecurityHeaders

    app = FastAPI()

    @app.get("/page", response_class=HTMLResponse)
    def page() -> str:
        return "<p>hello</p>"

    app.add_middleware(SecurityHeaders)
    with TestClient(app) as test_client:
        policy = test_client.get("/page").headers["Content-Security-Policy"]
    assert policy == CSP_HTML
    assert "script-src 'self'" in policy and "unsafe-inline" not in policy


# ---- CSV formula injection -----------------------------------------------------------------------


def test_the_leaderboard_csv_never_holds_a_formula(client: Any, loaded: Session) -> None:
    db = loaded
    headers = token_for(db, make_user(db, "mallory"))
    method = '=HYPERLINK("http://evil.example/?x="&A1,"click")'
    setting = "+cmd|' /C calc'!A0"
    sub_id = _scored(client, db, headers, method=method, setting=setting)
    assert client.post(f"/api/v1/submissions/{sub_id}/publish", headers=headers).status_code == 200
    response = client.get("/api/v1/leaderboards/odometry/export.csv")
    assert response.status_code == 200, response.text
    rows = list(csv.reader(io.StringIO(response.text)))
    header, entry = rows[0], rows[1]
    cells = dict(zip(header, entry, strict=True))
    assert cells["method"] == "'" + method
    assert cells["setting"] == "'" + setting
    assert all(not c.startswith(("=", "+", "@", "\t", "\r")) for c in entry)
    assert cells["rank"] == "1" and float(cells["ate_rmse_m"]) > 0  # numbers stay numbers


# ---- privacy -------------------------------------------------------------------------------------


def test_an_admin_may_hide_but_not_publish_another_users_private_submission(
    client: Any, loaded: Session
) -> None:
    db = loaded
    owner = token_for(db, make_user(db, "owner"))
    admin = token_for(db, make_user(db, "root", admin=True))
    sub_id = _scored(client, db, owner)
    refused = client.post(f"/api/v1/submissions/{sub_id}/publish", headers=admin)
    assert refused.status_code == 403, refused.text
    assert refused.json() == {
        "error": "not_owner",
        "detail": f"submission {sub_id} is not yours: only its owner can publish it",
    }
    assert client.get(f"/api/v1/submissions/{sub_id}").status_code == 404  # still private
    assert client.post(f"/api/v1/submissions/{sub_id}/publish", headers=owner).status_code == 200
    assert client.get(f"/api/v1/submissions/{sub_id}").status_code == 200
    hidden = client.post(f"/api/v1/admin/submissions/{sub_id}", headers=admin, json={"hidden": True})
    assert hidden.status_code == 200
    assert client.get(f"/api/v1/submissions/{sub_id}").status_code == 404
    assert client.post(f"/api/v1/submissions/{sub_id}/unpublish", headers=admin).status_code == 200


def test_hidden_sessions_never_show_the_fitted_transform_but_keep_their_numbers(
    client: Any, loaded: Session
) -> None:
    db = loaded
    owner = token_for(db, make_user(db, "owner"))
    admin = token_for(db, make_user(db, "root", admin=True))
    sub_id = _scored(client, db, owner)
    client.post(f"/api/v1/submissions/{sub_id}/publish", headers=owner)
    for headers in (owner, admin, {}):
        response = client.get(f"/api/v1/submissions/{sub_id}", headers=headers)
        assert response.status_code == 200, response.text
        sessions = response.json()["results"]["sessions"]
        assert set(sessions) == set(TEST_SESSIONS)
        for name in TEST_SESSIONS:
            alignment = sessions[name]["alignment"]
            assert "rotation" not in alignment and "translation" not in alignment
            assert alignment["method"] == "posyaw" and alignment["scale"] == 1.0
            assert sessions[name]["ate"]["trans"]["rmse"] > 0
        assert '"rotation"' not in response.text and '"translation"' not in response.text


def test_status_shows_counts_and_nothing_about_any_user(client: Any, loaded: Session) -> None:
    db = loaded
    owner_user = make_user(db, "secretive")
    _scored(client, db, token_for(db, owner_user), method="unreleased-method")
    response = client.get("/api/v1/status")
    assert response.status_code == 200
    body = response.json()
    assert set(body) == {
        "submissions",
        "finished_last_hour",
        "finished_last_day",
        "median_upload_to_score_s_last_day",
        "scored_last_day",
        "median_upload_to_score_s_last_100",
        "scored_last_100",
    }
    assert all(isinstance(v, int) for v in body["submissions"].values())
    assert "secretive" not in response.text and "unreleased-method" not in response.text
    assert set(body["submissions"]) <= {s.value for s in SubmissionStatus}  # statuses, not users


# ---- archives over the API (both backends) -------------------------------------------------------


def test_archives_with_lying_headers_duplicates_or_over_the_caps_are_refused_naming_why(
    client: Any, api_settings: Any, loaded: Session
) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.submissions.test_archive import NAMES, _patch_central_size, _patch_directory_count, _zip

    db = loaded
    headers = token_for(db, make_user(db, "alice"))
    good = trajectory_archive()
    wrong_size = upload(
        client, headers, _patch_central_size(_zip([(NAMES[0], b"a\n"), (NAMES[1], b"b\n")]), 0, 9)
    )
    assert wrong_size.status_code == 422, wrong_size.text
    assert wrong_size.json() == {
        "error": "invalid_archive",
        "detail": f"zip header of member '{NAMES[0]}': declares 9 bytes, the content holds 2",
    }
    wrong_count = upload(client, headers, _patch_directory_count(good, 7))
    assert wrong_count.status_code == 422 and "counts 7 entries" in wrong_count.json()["detail"]
    with pytest.warns(UserWarning):
        twice = _zip([(NAMES[0], b"a\n"), (NAMES[1], b"b\n"), (NAMES[1], b"c\n")])
    duplicate = upload(client, headers, twice)
    assert duplicate.status_code == 422 and "appears twice" in duplicate.json()["detail"]
    small = api_settings.model_copy(update={"max_member_bytes": 1000, "max_uncompressed_bytes": 1500})
    with TestClient(create_app(small)) as capped:
        member = capped.post(
            "/api/v1/submissions",
            headers=headers,
            data={"track": "odometry", "method_name": "m"},
            files={"file": ("r.zip", good, "application/zip")},
        )
    assert member.status_code == 413, member.text
    assert member.json()["error"] == "archive_too_large"
    assert "the limit per file (MAX_MEMBER_BYTES) is 1000" in member.json()["detail"]
