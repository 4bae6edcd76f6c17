"""The leaderboard's read API: pages, ETags, caching headers, a streamed CSV, and a bounded wait
(503 + Retry-After) instead of a frozen service when every database slot is taken."""

from __future__ import annotations

import asyncio
import csv
import io
import re
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy.orm import Session

from app.leaderboard import endpoints
from tests.leaderboard.fabricate import fabricate_entries
from tests.service_helpers import TEST_SESSIONS, load_tiny, make_user, token_for


@pytest.fixture
def board(db: Session, tmp_path: Path) -> list[int]:
    load_tiny(db, tmp_path / "bench")
    return fabricate_entries(db, "odometry", 130)


def test_the_json_board_is_paginated_with_a_default_of_100(client: Any, board: list[int]) -> None:
    first = client.get("/api/v1/leaderboards/odometry").json()
    assert (first["total"], first["offset"], first["limit"], len(first["entries"])) == (130, 0, 100, 100)
    second = client.get("/api/v1/leaderboards/odometry", params={"offset": 100}).json()
    assert [e["rank"] for e in second["entries"]] == list(range(101, 131))
    ids = [e["submission_id"] for e in first["entries"] + second["entries"]]
    assert sorted(ids) == sorted(board)
    for bad in ({"limit": 0}, {"limit": 1001}, {"offset": -1}):
        response = client.get("/api/v1/leaderboards/odometry", params=bad)
        assert response.status_code == 422, bad
        assert response.json()["error"] == "invalid_request"


def test_etag_answers_304_and_changes_with_the_board(client: Any, board: list[int], db: Session) -> None:
    response = client.get("/api/v1/leaderboards/odometry", params={"limit": 5})
    etag = response.headers["etag"]
    assert response.headers["cache-control"] == "public, max-age=10"
    assert "Authorization" in response.headers["vary"]
    again = client.get("/api/v1/leaderboards/odometry", params={"limit": 5}, headers={"If-None-Match": etag})
    assert again.status_code == 304
    assert again.content == b""
    assert again.headers["etag"] == etag
    other_page = client.get(
        "/api/v1/leaderboards/odometry", params={"limit": 6}, headers={"If-None-Match": etag}
    )
    assert other_page.status_code == 200
    from sqlalchemy import update

    from app.models import Submission

    top = response.json()["entries"][0]["submission_id"]
    db.execute(update(Submission).where(Submission.id == top).values(hidden=True))
    db.commit()
    changed = client.get(
        "/api/v1/leaderboards/odometry", params={"limit": 5}, headers={"If-None-Match": etag}
    )
    assert changed.status_code == 200
    assert changed.headers["etag"] != etag


def test_a_reader_with_a_token_gets_a_private_response(client: Any, board: list[int], db: Session) -> None:
    headers = token_for(db, make_user(db, "reader"))
    response = client.get("/api/v1/leaderboards/odometry", headers=headers)
    assert response.status_code == 200
    assert response.headers["cache-control"] == "private, no-cache"


def test_session_boards_are_paginated_too(client: Any, board: list[int]) -> None:
    from tests.service_helpers import TEST_SESSIONS

    page = client.get(f"/api/v1/leaderboards/odometry/sessions/{TEST_SESSIONS[0]}", params={"limit": 7})
    assert page.status_code == 200
    body = page.json()
    assert (body["total"], len(body["entries"])) == (130, 7)
    assert "etag" in page.headers


def test_csv_is_streamed_page_by_page_and_holds_every_entry(
    client: Any, board: list[int], monkeypatch: Any
) -> None:
    monkeypatch.setattr(endpoints, "CSV_PAGE", 17)
    response = client.get("/api/v1/leaderboards/odometry/export.csv")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(response.text)))
    assert rows[0][:6] == ["rank", "submission_id", "method", "owner", "setting", "complete"]
    assert [int(r[0]) for r in rows[1:]] == list(range(1, 131))
    assert sorted(int(r[1]) for r in rows[1:]) == sorted(board)
    json_ids = [
        e["submission_id"]
        for offset in (0, 100)
        for e in client.get("/api/v1/leaderboards/odometry", params={"offset": offset}).json()["entries"]
    ]
    assert [int(r[1]) for r in rows[1:]] == json_ids


def test_requests_wait_a_bounded_time_for_a_database_slot_then_get_503(
    api_settings: Any, broker: Any, db: Session, tmp_path: Path
) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app

    load_tiny(db, tmp_path / "bench")
    settings = api_settings.model_copy(update={"db_pool_size": 2, "db_wait_s": 0.3})
    app = create_app(settings)
    with TestClient(app, raise_server_exceptions=False) as client:
        assert client.get("/api/v1/leaderboards/odometry").status_code == 200
        slots: asyncio.Semaphore = app.state.db_slots
        # Take every slot from inside the app's event loop, as two long requests would.
        client.portal.call(slots.acquire)
        client.portal.call(slots.acquire)
        busy = client.get("/api/v1/leaderboards/odometry")
        assert busy.status_code == 503
        assert busy.json()["error"] == "busy"
        assert int(busy.headers["retry-after"]) >= 1
        slots.release()
        assert client.get("/api/v1/leaderboards/odometry").status_code == 200
        slots.release()


def test_anonymous_pages_come_from_the_micro_cache_for_its_ttl_readers_with_a_token_never(
    api_settings: Any, broker: Any, db: Session, board: list[int]
) -> None:
    from fastapi.testclient import TestClient
    from sqlalchemy import update

    from app.main import create_app
    from app.models import Submission

    app = create_app(api_settings.model_copy(update={"public_cache_s": 60.0}))
    headers = token_for(db, make_user(db, "reader"))
    with TestClient(app, raise_server_exceptions=False) as client:
        first = client.get("/api/v1/leaderboards/odometry", params={"limit": 3})
        top = first.json()["entries"][0]["submission_id"]
        db.execute(update(Submission).where(Submission.id == top).values(hidden=True))
        db.commit()
        again = client.get("/api/v1/leaderboards/odometry", params={"limit": 3})
        assert again.headers["etag"] == first.headers["etag"]  # within the TTL: the same rendering
        assert again.headers["x-content-type-options"] == "nosniff"  # still through the outer layers
        revalidated = client.get(
            "/api/v1/leaderboards/odometry",
            params={"limit": 3},
            headers={"If-None-Match": first.headers["etag"]},
        )
        assert revalidated.status_code == 304
        other_page = client.get("/api/v1/leaderboards/odometry", params={"limit": 4})
        assert top not in [e["submission_id"] for e in other_page.json()["entries"]]  # its own key
        # A change committed through this process clears its renderings (read your writes).
        client.post("/api/v1/tokens", json={"name": "t2", "login": "reader", "password": "password-123"})
        after_write = client.get("/api/v1/leaderboards/odometry", params={"limit": 3})
        assert top not in [e["submission_id"] for e in after_write.json()["entries"]]
        with_token = client.get("/api/v1/leaderboards/odometry", params={"limit": 3}, headers=headers)
        assert top not in [e["submission_id"] for e in with_token.json()["entries"]]
        app.state.public_cache.ttl_s = 0.0
        fresh = client.get("/api/v1/leaderboards/odometry", params={"limit": 3})
        assert top not in [e["submission_id"] for e in fresh.json()["entries"]]


def test_the_json_board_sorts_by_any_column_in_the_database_and_keeps_the_ranks(
    client: Any, board: list[int]
) -> None:
    ranked = client.get("/api/v1/leaderboards/odometry", params={"limit": 1000}).json()["entries"]
    rank_of = {e["submission_id"]: e["rank"] for e in ranked}
    pages = [
        client.get(
            "/api/v1/leaderboards/odometry",
            params={"sort": "ate_rmse_m", "order": "desc", "limit": 50, "offset": offset},
        ).json()
        for offset in (0, 50, 100)
    ]
    assert {(p["sort"], p["order"], p["total"]) for p in pages} == {("ate_rmse_m", "desc", 130)}
    shown = [e for p in pages for e in p["entries"]]
    values = [e["metrics"]["ate_rmse_m"] for e in shown]
    assert len(shown) == 130 and values == sorted(values, reverse=True)
    assert all(e["rank"] == rank_of[e["submission_id"]] for e in shown)
    by_date = client.get("/api/v1/leaderboards/odometry", params={"sort": "date", "limit": 3}).json()
    assert by_date["order"] == "desc"  # newest first by default
    assert [e["submission_id"] for e in by_date["entries"]] == sorted(board)[-1:-4:-1]
    session = client.get(
        f"/api/v1/leaderboards/odometry/sessions/{TEST_SESSIONS[0]}", params={"sort": "method", "limit": 5}
    ).json()
    names = [e["method_name"].lower() for e in session["entries"]]
    assert session["sort"] == "method" and names == sorted(names)


@pytest.mark.parametrize(
    ("params", "detail"),
    [
        (
            {"sort": "nope"},
            r"sort='nope' is not a column of {board} "
            r"\(allowed: rank, method, setting, runtime, date, t_err_pct, ",
        ),
        ({"order": "up"}, r"order='up' is not an order \(allowed: asc, desc\)"),
        ({"sort": "rank", "order": "ASC"}, r"order='ASC' is not an order \(allowed: asc, desc\)"),
    ],
)
def test_a_bad_sort_or_order_is_a_400_naming_it_and_the_allowed_values(
    client: Any, board: list[int], params: dict[str, str], detail: str
) -> None:
    session = TEST_SESSIONS[0]
    for path, name in (
        ("/api/v1/leaderboards/odometry", "track 'odometry'"),
        (f"/api/v1/leaderboards/odometry/sessions/{session}", f"track 'odometry', session '{session}'"),
    ):
        response = client.get(path, params=params)
        assert response.status_code == 400, path
        assert response.json()["error"] == "bad_query"
        assert re.match(detail.replace("{board}", re.escape(name)), response.json()["detail"]), path
