"""Public pages: status codes, strict HTML, escaping, sorting and filtering, error pages, query counts."""

from __future__ import annotations

import re
from typing import Any

import pytest
from sqlalchemy import Engine, event
from sqlalchemy.orm import Session

from tests.pages.conftest import parse_strict, scored
from tests.service_helpers import TEST_SESSIONS, make_user

XSS = "<script>alert(1)</script>"


def _methods_in_order(html: str) -> list[str]:
    return re.findall(r'<a class="name" href="/methods/\d+">([^<]*)</a>', html)


@pytest.mark.parametrize(
    "path",
    [
        "/",
        "/leaderboards/odometry",
        "/leaderboards/mapping",
        "/leaderboards/place-recognition",
        f"/leaderboards/odometry/sessions/{TEST_SESSIONS[0]}",
        "/status",
        "/metrics",
        "/account/login",
        "/account/register",
    ],
)
def test_every_public_page_is_200_strict_html_with_the_security_headers(
    web: Any, tiny: Session, path: str
) -> None:
    alice = make_user(tiny, "alice")
    scored(tiny, alice, "alpha", setting="mono")
    response = web.get(path)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/html")
    parse_strict(response.text)
    assert "script-src 'self'" in response.headers["content-security-policy"]
    assert "<script" not in response.text  # pages need no script at all


def test_home_shows_the_sessions_table_the_tracks_and_their_leaders(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    scored(tiny, alice, "alpha")
    html = web.get("/").text
    for session in TEST_SESSIONS:
        assert session in html
    for track in ("odometry", "mapping", "place-recognition"):
        assert f'href="/leaderboards/{track}"' in html
    assert "alpha" in html
    assert "ground truth version <code>1</code>" in html


def test_home_without_a_benchmark_says_how_to_load_one(web: Any, db: Session) -> None:
    response = web.get("/")
    assert response.status_code == 200
    assert "drivebench dataset load" in response.text
    parse_strict(response.text)


def test_a_method_named_like_a_script_is_shown_as_text(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    scored(tiny, alice, XSS, hardware=XSS, setting="mono")
    for path in ("/", "/leaderboards/odometry", f"/leaderboards/odometry/sessions/{TEST_SESSIONS[0]}"):
        html = web.get(path).text
        assert XSS not in html
        assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html


def test_leaderboard_sorts_by_any_column_and_filters_by_setting(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    scored(tiny, alice, "slow", setting="stereo", runtime_s=9.0)
    scored(tiny, alice, "fast", setting="mono", runtime_s=0.5)
    scored(tiny, alice, "middle", setting="mono", runtime_s=2.0)
    # Equal scores (same archive): rank goes to the earlier submission.
    assert _methods_in_order(web.get("/leaderboards/odometry").text) == ["slow", "fast", "middle"]
    by_runtime = web.get("/leaderboards/odometry?sort=runtime").text
    assert _methods_in_order(by_runtime) == ["fast", "middle", "slow"]
    assert _methods_in_order(web.get("/leaderboards/odometry?sort=runtime&order=desc").text) == [
        "slow",
        "middle",
        "fast",
    ]
    assert _methods_in_order(web.get("/leaderboards/odometry?sort=method").text) == ["fast", "middle", "slow"]
    mono = web.get("/leaderboards/odometry?setting=mono&sort=runtime").text
    assert _methods_in_order(mono) == ["fast", "middle"]
    assert '<option value="mono" selected>' in mono
    assert "export.csv?setting=mono" in mono


def test_leaderboard_shows_units_directions_badges_and_versions(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    sub_id = scored(tiny, alice, "alpha", anonymous=True)
    from app.models import Submission

    row = tiny.get(Submission, sub_id)
    assert row is not None
    row.is_baseline = True
    row.verified = True
    tiny.commit()
    html = web.get("/leaderboards/odometry").text
    assert 't_err <span class="unit">(%)</span> <span class="better" title="lower is better">↓</span>' in html
    assert 'coverage <span class="better" title="higher is better">↑</span>' in html
    for badge in ("baseline", "anonymous", "verified"):
        assert f'<span class="badge {badge}">{badge}</span>' in html
    assert "by alice" not in html  # anonymous to a visitor
    assert "gt v1 · " in html


def test_bad_table_queries_are_400_pages_naming_the_columns(web: Any, tiny: Session) -> None:
    response = web.get("/leaderboards/odometry?sort=nope")
    assert response.status_code == 400
    assert "t_err_pct" in response.text and response.headers["content-type"].startswith("text/html")
    assert web.get("/leaderboards/odometry?order=up").status_code == 400
    assert web.get("/leaderboards/odometry?page=0").status_code == 422


def test_unknown_pages_are_html_404_and_the_api_keeps_json(web: Any, tiny: Session) -> None:
    page = web.get("/leaderboards/no-such-track")
    assert page.status_code == 404 and page.headers["content-type"].startswith("text/html")
    assert "no track &#39;no-such-track&#39;" in page.text
    parse_strict(page.text)
    api = web.get("/api/v1/leaderboards/no-such-track")
    assert api.status_code == 404 and api.json()["error"] == "track_not_found"
    assert web.get("/api/v1/nothing").json() == {"error": "not_found", "detail": "Not Found"}
    assert web.get("/no/such/page").status_code == 404
    assert web.get("/-/nothing").json() == {"error": "not_found", "detail": "Not Found"}
    wrong_method = web.delete("/status")
    assert wrong_method.status_code == 405 and wrong_method.headers["content-type"].startswith("text/html")
    assert web.delete("/api/v1/benchmark").json()["error"] == "method_not_allowed"


def test_the_stylesheet_is_served_with_cache_headers(web: Any) -> None:
    home = web.get("/").text
    href = re.search(r'href="(/static/style\.css\?v=[0-9a-f]+)"', home)
    assert href
    response = web.get(href.group(1))
    assert response.status_code == 200 and response.headers["content-type"].startswith("text/css")
    assert response.headers["cache-control"] == "public, max-age=86400"
    assert web.get("/static/nope.css").status_code == 404


def test_status_and_metrics_pages_show_their_facts(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    scored(tiny, alice, "alpha")
    status = web.get("/status").text
    assert '<td>scored</td><td class="n">1</td>' in status
    metrics = web.get("/metrics").text
    assert "<h1>" in metrics and "<table>" in metrics  # Markdown headings and tables are rendered
    assert "drivebench evaluate" in metrics


@pytest.mark.parametrize(
    "path",
    [
        "/leaderboards/odometry",
        "/leaderboards/odometry?sort=runtime&order=desc",
        "/leaderboards/odometry?sort=t_err_pct&setting=mono",
        f"/leaderboards/odometry/sessions/{TEST_SESSIONS[0]}?sort=method",
    ],
)
def test_leaderboard_page_queries_do_not_grow_with_the_entries(web: Any, tiny: Session, path: str) -> None:
    alice = make_user(tiny, "alice")

    def queries_for_board() -> int:
        # Every engine (the app's own included): the page's SQL statements, nothing else runs now.
        count = 0

        def counter(*_: Any) -> None:
            nonlocal count
            count += 1

        event.listen(Engine, "before_cursor_execute", counter)
        try:
            assert web.get(path).status_code == 200
        finally:
            event.remove(Engine, "before_cursor_execute", counter)
        return count

    scored(tiny, alice, "m1", setting="mono")
    one = queries_for_board()
    for name in ("m2", "m3", "m4"):
        scored(tiny, make_user(tiny, f"user-{name}"), name, setting="mono")
    assert _methods_in_order(web.get(path).text) == ["m1", "m2", "m3", "m4"]
    assert one > 0
    assert queries_for_board() == one


def test_a_sorted_page_shows_the_boards_ranks_and_pages_in_the_database(web: Any, tiny: Session) -> None:
    from tests.leaderboard.fabricate import fabricate_entries

    fabricate_entries(tiny, "odometry", 120, users=4)
    first = web.get("/leaderboards/odometry?sort=t_err_pct&order=desc").text
    third = web.get("/leaderboards/odometry?sort=t_err_pct&order=desc&page=3").text
    ranks = [int(r) for r in re.findall(r"<tr(?: class=\"incomplete\")?>\n  <td>(\d+)</td>", first)]
    assert len(ranks) == 50 and len(set(ranks)) == 50 and ranks != sorted(ranks)
    assert "page 1 of 3" in first and "page 3 of 3" in third
    assert len(_methods_in_order(third)) == 20
    assert 'href="?sort=t_err_pct&amp;order=desc&amp;page=2">next' in first
    board = web.get(
        "/api/v1/leaderboards/odometry", params={"sort": "t_err_pct", "order": "desc", "limit": 50}
    )
    assert [e["rank"] for e in board.json()["entries"]] == ranks


def test_home_links_each_tracks_per_session_boards_and_they_answer(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    scored(tiny, alice, "alpha")
    html = web.get("/").text
    links = re.findall(r'href="(/leaderboards/[a-z-]+/sessions/[^"]+)"', html)
    assert len(links) == 3 * len(TEST_SESSIONS)
    for link in links:
        assert web.get(link).status_code == 200, link
    session_board = web.get(f"/leaderboards/odometry/sessions/{TEST_SESSIONS[1]}").text
    assert f"Session <code>{TEST_SESSIONS[1]}</code>" in session_board
    assert _methods_in_order(session_board) == ["alpha"]
    assert web.get("/leaderboards/odometry/sessions/B2_F1/nope").status_code == 404


def test_a_session_board_shows_the_sessions_facts_and_a_pair_board_both(web: Any, tiny: Session) -> None:
    from tests.service_helpers import MAPPING_SESSION

    def facts(html: str) -> list[list[str]]:
        document = parse_strict(html)
        ns = {"h": "http://www.w3.org/1999/xhtml"}
        rows = document.findall(".//h:table[@class='compact session-facts']/h:tbody/h:tr", ns)
        return [["".join(td.itertext()) for td in row.findall("h:td", ns)] for row in rows]

    odometry = facts(web.get(f"/leaderboards/odometry/sessions/{TEST_SESSIONS[0]}").text)
    assert [row[:4] for row in odometry] == [[TEST_SESSIONS[0], "B2_F1", "test", "test"]]
    assert odometry[0][-1] == "hidden"
    pair = facts(web.get(f"/leaderboards/place-recognition/sessions/{TEST_SESSIONS[1]}").text)
    assert [row[0] for row in pair] == [MAPPING_SESSION, TEST_SESSIONS[1]]


def test_an_incomplete_entry_is_marked_and_ranked_below_and_its_session_row_says_why(
    web: Any, tiny: Session
) -> None:
    from app.benchmarks.naming import session_to_filename
    from app.submissions.scoring import score_submission
    from tests.service_helpers import estimate_text, submit, zip_archive

    alice = make_user(tiny, "alice")
    # The second session's timestamps are shifted away from the ground truth's: it cannot be scored.
    shifted = "\n".join(
        f"{float(p[0]) + 500.0!r} {' '.join(p[1:])}"
        for p in (line.split() for line in estimate_text(2).splitlines())
    )
    archive = zip_archive(
        {
            session_to_filename(TEST_SESSIONS[0]): estimate_text(1, scale=1.0001),
            session_to_filename(TEST_SESSIONS[1]): shifted,
        }
    )
    partial = submit(tiny, alice, archive, method="partial")
    assert score_submission(tiny, partial.id, worker_id="w").action == "scored"
    partial.published = True
    tiny.commit()
    scored(tiny, alice, "whole")
    html = web.get("/leaderboards/odometry").text
    assert _methods_in_order(html) == ["whole", "partial"]
    assert html.count('<tr class="incomplete">') == 1
    assert (
        '<span class="badge incomplete" title="some sessions could not be scored">incomplete</span>' in html
    )
    page = web.get(f"/submissions/{partial.id}").text
    assert "<td>no</td>" in page  # the session that could not be scored


def test_status_shows_the_median_time_from_upload_to_score(web: Any, tiny: Session) -> None:
    from app.pages.web import fmt_duration

    empty = web.get("/status").text
    assert '<dd id="median-day">– <small>(over 0 scored)</small></dd>' in empty
    scored(tiny, make_user(tiny, "alice"), "alpha")
    html = web.get("/status").text
    parse_strict(html)
    assert re.search(r'<dd id="median-day">\d+\.\d\d s <small>\(over 1 scored\)</small></dd>', html), html
    assert re.search(r'<dd id="median-last">\d+\.\d\d s <small>\(over 1\)</small></dd>', html)
    api = web.get("/api/v1/status").json()
    assert api["scored_last_day"] == 1 and api["median_upload_to_score_s_last_day"] > 0
    assert [fmt_duration(s) for s in (0.84, 12.34, 245.0, 7380.0)] == [
        "0.84 s",
        "12.3 s",
        "4 min 05 s",
        "2 h 03 min",
    ]


def test_anonymous_board_pages_are_shared_for_the_ttl_pages_of_a_logged_in_user_never(
    api_settings: Any, broker: Any, tiny: Session
) -> None:
    from fastapi.testclient import TestClient
    from sqlalchemy import update

    from app.main import create_app
    from app.models import Submission
    from app.pages.web import CONTENT_SECURITY_POLICY
    from tests.pages.conftest import log_in

    alice = make_user(tiny, "alice")
    top = scored(tiny, alice, "first-method")
    scored(tiny, alice, "second-method")
    app = create_app(api_settings.model_copy(update={"public_cache_s": 60.0}))
    with (
        TestClient(app, base_url="https://testserver") as visitor,
        TestClient(app, base_url="https://testserver") as member,
    ):
        first = visitor.get("/leaderboards/odometry")
        assert first.status_code == 200 and "first-method" in first.text
        assert first.headers["cache-control"] == "public, max-age=10" and "set-cookie" not in first.headers
        assert first.headers["content-security-policy"] == CONTENT_SECURITY_POLICY
        assert first.headers["content-type"].startswith("text/html")
        tiny.execute(update(Submission).where(Submission.id == top).values(hidden=True))
        tiny.commit()
        again = visitor.get("/leaderboards/odometry")
        assert again.headers["etag"] == first.headers["etag"] and again.text == first.text  # within the TTL
        assert again.headers["content-security-policy"] == CONTENT_SECURITY_POLICY
        assert (
            visitor.get(
                "/leaderboards/odometry", headers={"If-None-Match": first.headers["etag"]}
            ).status_code
            == 304
        )
        assert "first-method" not in visitor.get("/leaderboards/odometry?sort=method").text  # its own key

        log_in(member)  # a write through this process: its renderings are forgotten (read your writes)
        own = member.get("/leaderboards/odometry")
        assert own.headers["cache-control"] == "private, no-cache"
        assert '<a href="/account">alice</a>' in own.text  # rendered for this reader
        # The member's rendering is not kept for visitors: they get one of their own, then share it.
        shared = visitor.get("/leaderboards/odometry")
        assert '<a href="/account">' not in shared.text and "first-method" not in shared.text
        assert shared.headers["cache-control"] == "public, max-age=10" and "set-cookie" not in shared.headers
        assert visitor.get("/leaderboards/odometry").headers["etag"] == shared.headers["etag"]


def test_a_page_that_sets_a_cookie_is_never_shared() -> None:
    from types import SimpleNamespace

    from fastapi import Request
    from fastapi.responses import HTMLResponse

    from app.core.http import MicroCache, public_page

    cache = MicroCache(60.0)
    scope = {
        "type": "http",
        "method": "GET",
        "path": "/leaderboards/odometry",
        "query_string": b"",
        "headers": [],
        "app": SimpleNamespace(state=SimpleNamespace(public_cache=cache)),
    }

    def with_cookie() -> HTMLResponse:
        response = HTMLResponse("<p>a form with a CSRF token</p>")
        response.set_cookie("drivebench_session", "secret")
        return response

    response = public_page(Request(scope), with_cookie)
    assert response.headers["cache-control"] == "private, no-cache" and "set-cookie" in response.headers
    assert cache.peek("/leaderboards/odometry?") is None
    shared = public_page(Request(scope), lambda: HTMLResponse("<p>plain</p>"))
    assert shared.headers["cache-control"] == "public, max-age=10"
    assert cache.peek("/leaderboards/odometry?") is not None
