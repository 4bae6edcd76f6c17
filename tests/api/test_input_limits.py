"""Values a schema or a column cannot hold are 422 JSON errors on SQLite and PostgreSQL alike, never a
500: ids beyond 32 bits, out-of-range or non-finite numbers, over-long text, NUL characters."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from sqlalchemy.orm import Session

from app.core.deps import MAX_ENTITY_ID
from app.submissions.scoring import score_submission
from tests.service_helpers import load_tiny, make_user, token_for, trajectory_archive, upload


@pytest.fixture
def alice(db: Session, tmp_path: Path) -> dict[str, str]:
    load_tiny(db, tmp_path / "bench")
    return token_for(db, make_user(db, "alice"))


@pytest.mark.parametrize("too_big", [MAX_ENTITY_ID + 1, 3_000_000_000, 2**63, 10**20])
def test_ids_beyond_32_bits_are_422_on_every_id_route(client: Any, alice: Any, too_big: int) -> None:
    for method, url in (
        ("GET", f"/api/v1/submissions/{too_big}"),
        ("POST", f"/api/v1/submissions/{too_big}/publish"),
        ("POST", f"/api/v1/submissions/{too_big}/withdraw"),
        ("GET", f"/api/v1/methods/{too_big}"),
        ("DELETE", f"/api/v1/tokens/{too_big}"),
    ):
        response = client.request(method, url, headers=alice)
        assert response.status_code == 422, (url, response.text)
        assert response.json()["error"] == "invalid_request"
    assert client.get("/api/v1/submissions/0", headers=alice).status_code == 422


@pytest.mark.parametrize(
    ("field", "value", "where"),
    [
        ("runtime_s", "-1", "runtime_s"),
        ("runtime_s", "nan", "runtime_s"),
        ("runtime_s", "inf", "runtime_s"),
        ("method_name", "m" * 101, "method_name"),
        ("description", "d" * 10_001, "description"),
    ],
)
def test_form_values_the_schema_refuses_are_422_naming_the_field(
    client: Any, alice: Any, field: str, value: str, where: str
) -> None:
    fields = {"method": value} if field == "method_name" else {field: value}
    response = upload(client, alice, trajectory_archive(), **fields)
    assert response.status_code == 422, response.text
    body = response.json()
    assert body["error"] == "invalid_request" and body["detail"].startswith(where)


def test_method_edits_beyond_the_columns_are_422(client: Any, alice: Any, db: Session) -> None:
    accepted = upload(client, alice, trajectory_archive())
    assert accepted.status_code == 202, accepted.text
    outcome = score_submission(db, accepted.json()["id"], worker_id="w1")
    db.commit()
    assert outcome.action == "scored", outcome.error
    method_id = client.get("/api/v1/methods", headers=alice).json()[0]["id"]
    url = f"/api/v1/methods/{method_id}"
    for body in ({"setting": "s" * 101}, {"runtime_s": -5}, {"hardware": "h" * 201}):
        response = client.patch(url, headers=alice, json=body)
        assert response.status_code == 422, (body, response.text)
    assert client.patch(url, headers=alice, json={"setting": "stereo+IMU"}).status_code == 200


def test_a_nul_character_in_the_url_is_422_naming_the_parameter(client: Any, alice: Any) -> None:
    leaderboard = client.get("/api/v1/leaderboards/a%00b")
    assert leaderboard.status_code == 422, leaderboard.text
    assert leaderboard.json() == {
        "error": "invalid_request",
        "detail": "path: NUL characters are not allowed",
    }
    query = client.get("/api/v1/leaderboards/odometry?setting=mono%00")
    assert query.status_code == 422, query.text
    assert query.json()["detail"] == "setting: NUL characters are not allowed"


@pytest.mark.parametrize("field", ["name", "login", "password"])
def test_a_nul_character_in_a_token_request_is_422_naming_the_field(
    client: Any, alice: Any, field: str
) -> None:
    body = {"name": "t", "login": "alice", "password": "password-123", field: "a\u0000b"}
    response = client.post("/api/v1/tokens", json=body)
    assert response.status_code == 422, response.text
    assert response.json() == {
        "error": "invalid_request",
        "detail": f"{field}: Value error, NUL characters are not allowed",
    }


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("description", "first line\nsecond\u0000", "NUL characters are not allowed"),
        ("method_name", "m\u0000", "NUL characters are not allowed"),
        ("method_name", "bell\u0007", "control character U+0007 is not allowed"),
        ("setting", "mono\u009b", "control character U+009B is not allowed"),
    ],
)
def test_nul_and_control_characters_in_upload_fields_are_422_naming_the_field(
    client: Any, alice: Any, field: str, value: str, message: str
) -> None:
    fields = {"method": value} if field == "method_name" else {field: value}
    response = upload(client, alice, trajectory_archive(), **fields)
    assert response.status_code == 422, response.text
    assert response.json() == {"error": "invalid_request", "detail": f"{field}: Value error, {message}"}


def test_a_nul_character_in_a_method_edit_is_422_and_newlines_in_a_description_are_kept(
    client: Any, alice: Any, db: Session
) -> None:
    accepted = upload(client, alice, trajectory_archive())
    assert accepted.status_code == 202, accepted.text
    method_id = client.get("/api/v1/methods", headers=alice).json()[0]["id"]
    url = f"/api/v1/methods/{method_id}"
    refused = client.patch(url, headers=alice, json={"hardware": "x\u0000"})
    assert refused.status_code == 422, refused.text
    assert refused.json()["detail"] == "hardware: Value error, NUL characters are not allowed"
    kept = client.patch(url, headers=alice, json={"description": "line one\n\tline two"})
    assert kept.status_code == 200 and kept.json()["description"] == "line one\n\tline two"
