"""The mapping board's rank confidence and robustness figure, and the place-recognition pair pages,
in Chromium against a real API process: axe-core finds no serious or critical violation, the
figure renders under the CSP (no console error) and screenshots are written for the README."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from app.benchmarks.naming import session_to_filename
from app.core.db import Database
from app.submissions.scoring import score_submission
from tests.e2e.stack import Stack, prepare_database, service_env
from tests.e2e.test_pages_browser import LAPTOP, PHONE, _check_accessibility, _context, _shoot, _watch
from tests.e2e.test_pages_browser import browser as browser  # the fixture, re-exported
from tests.service_helpers import (
    MAPPING_SESSION,
    TEST_SESSIONS,
    estimate_text,
    make_user,
    submit,
    trajectory_archive,
    zip_archive,
)

MAPPING_ENTRIES = (("ORB-SLAM-like", 1.002), ("twin of it", 1.002), ("LidarSLAM", 1.01), ("drifty", 1.2))


@pytest.fixture
def ranked_site(pg_url: str, redis_broker: str, tmp_path: Path) -> Iterator[Stack]:
    prepare_database(pg_url, tmp_path / "bench")
    database = Database(pg_url)
    try:
        with database.session() as db:
            owner = make_user(db, "dana")
            archives = [
                (name, "mapping", trajectory_archive(TEST_SESSIONS, scale=scale))
                for name, scale in MAPPING_ENTRIES
            ]
            localizations = {
                session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::20])
                for i, name in enumerate(TEST_SESSIONS)
            }
            archives.append(("PlaceRec", "place-recognition", zip_archive(localizations)))
            for method, track, content in archives:
                sub = submit(db, owner, content, method=method, track=track)
                assert score_submission(db, sub.id, worker_id="w").action == "scored"
                sub.published = True
                db.commit()
    finally:
        database.dispose()
    stack = Stack(env=service_env(pg_url, redis_broker, tmp_path / "data"), log_dir=tmp_path / "logs")
    try:
        stack.start_api()
        yield stack
    finally:
        stack.stop()


@pytest.mark.services
@pytest.mark.parametrize("width", ["laptop", "phone"])
def test_rank_confidence_robustness_and_pair_pages_are_accessible(
    ranked_site: Stack, browser: Any, width: str
) -> None:
    context = _context(browser, LAPTOP if width == "laptop" else PHONE)
    try:
        page = context.new_page()
        errors = _watch(page)
        response = page.goto(ranked_site.url + "/leaderboards/mapping")
        assert response is not None and response.status == 200
        assert page.locator("section.robustness svg polyline").count() == 4
        assert page.locator("abbr.tied").count() == 1  # the twin, tied with the entry above it
        assert page.locator("td .ci").count() == 4
        _check_accessibility(page)
        _shoot(page, "leaderboard-mapping", width)
        for path in (
            "/leaderboards/place-recognition",
            f"/leaderboards/place-recognition/sessions/{TEST_SESSIONS[0]}",
        ):
            response = page.goto(ranked_site.url + path)
            assert response is not None and response.status == 200, path
            assert f"{MAPPING_SESSION} → {TEST_SESSIONS[0]}" in page.inner_text("main")
            _check_accessibility(page)
        assert errors == []
    finally:
        context.close()
