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


def test_a_nul_character_in_text_is_refused_not_a_crash(client: Any, alice: Any) -> None:
    leaderboard = client.get("/api/v1/leaderboards/a%00b")
    assert leaderboard.status_code in (404, 422), leaderboard.text
    # PostgreSQL text cannot hold NUL (422); SQLite stores it. Neither may crash.
    token = client.post("/api/v1/tokens", headers=alice, json={"name": "a\u0000b"})
    assert token.status_code in (201, 422), token.text
    if token.status_code == 422:
        assert token.json()["error"] == "invalid_value"
