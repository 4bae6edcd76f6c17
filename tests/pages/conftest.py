"""Fixtures of the page tests: a browser-like client (HTTPS, so Secure cookies are sent back)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import html5lib
import pytest
from sqlalchemy.orm import Session

from app.core.settings import Settings
from app.submissions.scoring import score_submission
from tests.service_helpers import submit

CSRF_RE = re.compile(r'name="csrf" value="([^"]+)"')


@pytest.fixture
def web(api_settings: Settings, broker: Any) -> Iterator[Any]:
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(
        create_app(api_settings), base_url="https://testserver", raise_server_exceptions=False
    ) as client:
        yield client


def parse_strict(text: str) -> Any:
    """The document parsed by html5lib in strict mode: any parse error fails the test."""
    return html5lib.HTMLParser(strict=True).parse(text)


def csrf_of(page_text: str) -> str:
    match = CSRF_RE.search(page_text)
    assert match, "the page has no form with a CSRF token"
    return match.group(1)


def scored(
    db: Session, user: Any, method: str, *, track: str = "odometry", published: bool = True, **form: Any
) -> int:
    from tests.service_helpers import trajectory_archive

    sub = submit(db, user, trajectory_archive(), method=method, track=track, **form)
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    sub.published = published
    db.commit()
    return int(sub.id)


def log_in(web: Any, login: str = "alice", password: str = "password-123") -> None:
    page = web.get("/account/login")
    response = web.post(
        "/account/login",
        data={"csrf": csrf_of(page.text), "login": login, "password": password, "next": "/account"},
        follow_redirects=False,
    )
    assert response.status_code == 303, response.text
