"""The upload form and the submission page: quota shown, CSRF, errors with file and line, privacy."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.models import Submission
from app.submissions.scoring import score_submission
from tests.pages.conftest import csrf_of, log_in, parse_strict, scored
from tests.service_helpers import TEST_SESSIONS, make_user, queued_tasks, trajectory_archive, zip_archive

XSS = "<script>alert(1)</script>"


def _upload(web: Any, content: bytes, **fields: str) -> Any:
    token = csrf_of(web.get("/submit").text)
    data = {"csrf": token, "track": "odometry", "method_name": "m1", "format": "tum", **fields}
    return web.post(
        "/submit",
        data=data,
        files={"file": ("results.zip", content, "application/zip")},
        follow_redirects=False,
    )


def test_the_form_needs_a_login_and_shows_the_quota(web: Any, tiny: Session) -> None:
    response = web.get("/submit", follow_redirects=False)
    assert response.status_code == 303 and response.headers["location"] == "/account/login?next=/submit"
    make_user(tiny, "alice")
    log_in(web)
    page = web.get("/submit")
    assert page.status_code == 200
    parse_strict(page.text)
    # The tiny benchmark allows 50 a day and 100 a month on every track.
    assert page.text.count('<td class="n">50</td>') == 3 and page.text.count('<td class="n">100</td>') == 3
    assert 'enctype="multipart/form-data"' in page.text


def test_an_upload_through_the_form_queues_it_and_its_page_refreshes_until_scored(
    web: Any, tiny: Session, broker: Any
) -> None:
    make_user(tiny, "alice")
    log_in(web)
    response = _upload(web, trajectory_archive(), method_name=XSS, setting="mono", runtime_s="0.5")
    assert response.status_code == 303, response.text
    sub_id = int(response.headers["location"].rsplit("/", 1)[1])
    assert queued_tasks(broker) == [("scoring.score_submission", [sub_id])]
    waiting = web.get(f"/submissions/{sub_id}")
    assert waiting.status_code == 200
    parse_strict(waiting.text)
    assert '<meta http-equiv="refresh" content="3">' in waiting.text
    assert XSS not in waiting.text and "&lt;script&gt;" in waiting.text
    tiny.rollback()
    assert score_submission(tiny, sub_id, worker_id="w").action == "scored"
    tiny.commit()
    done = web.get(f"/submissions/{sub_id}").text
    assert 'http-equiv="refresh"' not in done
    assert '<span class="status status-scored" id="status">scored</span>' in done
    for session in TEST_SESSIONS:
        assert f"<code>{session}</code>" in done
    assert f'action="/account/submissions/{sub_id}/publish"' in done
    row = tiny.scalars(select(Submission).where(Submission.id == sub_id)).one()
    assert (row.method.setting, row.method.runtime_s) == ("mono", 0.5)


def test_a_bad_archive_is_an_error_page_naming_the_file_and_line(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    log_in(web)
    from app.benchmarks.naming import session_to_filename

    members = {session_to_filename(name): "1.0 2.0 oops\n" for name in TEST_SESSIONS}
    response = _upload(web, zip_archive(members))
    # The archive's layout is fine, so it is accepted; the worker reads the files and rejects it.
    assert response.status_code == 303
    sub_id = int(response.headers["location"].rsplit("/", 1)[1])
    tiny.rollback()
    assert score_submission(tiny, sub_id, worker_id="w").action == "rejected"
    tiny.commit()
    text = web.get(f"/submissions/{sub_id}").text
    assert 'status-rejected" id="status">rejected</span>' in text and 'http-equiv="refresh"' not in text
    assert f"{session_to_filename(TEST_SESSIONS[0])}:1: expected 8 columns, found 3" in text
    parse_strict(text)


def test_the_form_refuses_a_missing_csrf_token(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    log_in(web)
    response = web.post(
        "/submit",
        data={"track": "odometry", "method_name": "m1"},
        files={"file": ("results.zip", trajectory_archive(), "application/zip")},
    )
    assert response.status_code == 403
    assert tiny.scalars(select(Submission)).all() == []


def test_a_private_submission_is_a_404_for_anyone_but_its_owner(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    make_user(tiny, "mallory")
    sub_id = scored(tiny, alice, "secret-method", published=False)
    assert web.get(f"/submissions/{sub_id}").status_code == 404  # a visitor
    log_in(web, "mallory")
    hidden = web.get(f"/submissions/{sub_id}")
    assert hidden.status_code == 404 and "secret-method" not in hidden.text
    assert hidden.headers["content-type"].startswith("text/html")
    web.cookies.clear()
    log_in(web, "alice")
    assert web.get(f"/submissions/{sub_id}").status_code == 200
    assert web.get("/submissions/999999").status_code == 404


def test_a_broken_archive_is_refused_at_once_with_an_html_error(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    log_in(web)
    response = _upload(web, b"this is not a zip file")
    assert response.status_code == 422 and response.headers["content-type"].startswith("text/html")
    assert "results.zip" in response.text
    parse_strict(response.text)
    bad_runtime = _upload(web, trajectory_archive(), runtime_s="fast")
    assert bad_runtime.status_code == 422 and "runtime_s" in bad_runtime.text


def test_a_form_without_a_file_is_a_422_page_naming_the_field(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    log_in(web)
    token = csrf_of(web.get("/submit").text)
    response = web.post("/submit", data={"csrf": token, "track": "odometry", "method_name": "m1"})
    assert response.status_code == 422 and response.headers["content-type"].startswith("text/html")
    assert "file: Field required" in response.text
    parse_strict(response.text)


def test_the_submission_page_shows_the_stored_figures_per_session_without_layout_jumps(
    web: Any, tiny: Session
) -> None:
    alice = make_user(tiny, "alice")
    sub_id = scored(tiny, alice, "plotted", published=False)
    log_in(web, "alice")
    page = web.get(f"/submissions/{sub_id}")
    assert page.status_code == 200
    document = parse_strict(page.text)
    ns = {"h": "http://www.w3.org/1999/xhtml"}
    images = document.findall(".//h:div[@class='figures']/h:figure/h:img", ns)
    # The tiny benchmark's test sessions are hidden: error and drift per session, no trajectory.
    assert len(images) == 4
    for img in images:
        assert img.get("src").startswith(f"/submissions/{sub_id}/figures/")
        assert (img.get("width"), img.get("height"), img.get("loading")) == ("640", "420", "lazy")
        assert any(session in img.get("alt") for session in TEST_SESSIONS)
    assert not any(img.get("alt").startswith("Top-down") for img in images)
    headings = [h.findtext("h:code", namespaces=ns) for h in document.findall(".//h:h3", ns)]
    assert headings == list(TEST_SESSIONS)
    # Each image is served to the owner by the session cookie, privately; to a visitor it is a 404.
    for img in images:
        image = web.get(img.get("src"))
        assert image.status_code == 200 and image.headers["content-type"] == "image/png"
        assert image.headers["cache-control"] == "private, no-store"
    web.cookies.clear()
    assert web.get(images[0].get("src")).status_code == 404


def test_the_form_and_the_api_parse_the_upload_fields_alike(web: Any, tiny: Session) -> None:
    """One parser (`app.submissions.forms`): the same refusal, word for word, and the same fields kept."""
    from html import escape

    from tests.service_helpers import token_for

    alice = make_user(tiny, "alice")
    headers = token_for(tiny, alice)
    log_in(web)
    for field, value in (("runtime_s", "fast"), ("runtime_s", "-1"), ("setting", "a\x07b")):
        api = web.post(
            "/api/v1/submissions",
            headers=headers,
            data={"track": "odometry", "method_name": "m1", "format": "tum", field: value},
            files={"file": ("results.zip", trajectory_archive(), "application/zip")},
        )
        assert api.status_code == 422, api.text
        detail = api.json()["detail"]
        assert detail.startswith(field)
        page = _upload(web, trajectory_archive(), **{field: value})
        assert page.status_code == 422 and escape(detail, quote=False) in page.text, (detail, page.text)
    kept = _upload(
        web,
        trajectory_archive(),
        method_name="  spaced  ",
        paper_url="https://example.org/paper",
        code_url="https://example.org/code",
        runtime_s=" 0.25 ",
    )
    assert kept.status_code == 303, kept.text
    row = tiny.scalars(select(Submission).order_by(Submission.id.desc())).first()
    assert row is not None
    assert (row.method.name, row.method.paper_url, row.method.code_url, row.method.runtime_s) == (
        "spaced",
        "https://example.org/paper",
        "https://example.org/code",
        0.25,
    )
