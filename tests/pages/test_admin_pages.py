"""Admin pages: admins only, the table with filters and pages, moderation and re-score forms that
call the admin API's services (audited the same way), CSRF, strict HTML."""

from __future__ import annotations

import re
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.models import RuleEvent, Submission
from tests.pages.conftest import csrf_of, log_in, parse_strict, scored
from tests.service_helpers import make_user, queued_tasks


def _ids_in_table(html: str) -> list[int]:
    return [int(i) for i in re.findall(r'<tr id="submission-(\d+)">', html)]


def test_admin_pages_are_404_to_visitors_and_403_to_users(web: Any, tiny: Session) -> None:
    make_user(tiny, "alice")
    page = web.get("/admin")
    assert page.status_code == 404 and page.headers["content-type"].startswith("text/html")
    log_in(web)
    refused = web.get("/admin")
    assert refused.status_code == 403 and "admin" in refused.text
    parse_strict(refused.text)
    token = csrf_of(web.get("/account").text)
    assert web.post("/admin/submissions/1/verify", data={"csrf": token}).status_code == 403
    assert web.post("/admin/rescore", data={"csrf": token}).status_code == 403


def test_the_table_lists_private_submissions_with_filters_and_pages(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    make_user(tiny, "root", admin=True)
    public = scored(tiny, alice, "alpha")
    private = scored(tiny, alice, "beta", published=False)
    mapping = scored(tiny, alice, "gamma", track="mapping")
    tiny.get(Submission, private).flagged = True  # type: ignore[union-attr]
    tiny.commit()
    log_in(web, "root")
    page = web.get("/admin")
    assert page.status_code == 200
    parse_strict(page.text)
    assert _ids_in_table(page.text) == [mapping, private, public]
    assert _ids_in_table(web.get("/admin?track=mapping").text) == [mapping]
    assert _ids_in_table(web.get("/admin?flagged=yes").text) == [private]
    assert _ids_in_table(web.get("/admin?flagged=no&track=odometry").text) == [public]
    assert _ids_in_table(web.get("/admin?status=rejected").text) == []
    bad = web.get("/admin?status=nope")
    assert bad.status_code == 400 and "no status &#39;nope&#39;" in bad.text
    assert web.get("/admin?track=nope").status_code == 404
    from app.submissions import views

    root = tiny.get(type(alice), alice.id + 1)
    assert root is not None and root.is_admin
    small = views.moderation_page(tiny, root, per_page=2, page=2)
    assert (small.total, small.pages, [r.id for r in small.rows]) == (3, 2, [public])


def test_an_admin_verifies_hides_and_marks_a_baseline_through_the_forms_audited(
    web: Any, tiny: Session
) -> None:
    alice = make_user(tiny, "alice")
    make_user(tiny, "root", admin=True)
    sub = scored(tiny, alice, "alpha")
    log_in(web, "root")
    page = web.get("/admin?track=odometry")
    token = csrf_of(page.text)
    back = "/admin?track=odometry&page=1"
    response = web.post(
        f"/admin/submissions/{sub}/verify", data={"csrf": token, "back": back}, follow_redirects=False
    )
    assert response.status_code == 303
    assert response.headers["location"] == f"/admin?track=odometry&page=1&notice=submission+{sub}+verified"
    shown = web.get(response.headers["location"]).text
    assert f"submission {sub} verified" in shown
    board = web.get("/leaderboards/odometry").text
    assert '<span class="badge verified">verified</span>' in board
    web.post(f"/admin/submissions/{sub}/baseline", data={"csrf": token})
    assert '<span class="badge baseline">baseline</span>' in web.get("/leaderboards/odometry").text
    web.post(f"/admin/submissions/{sub}/hide", data={"csrf": token})
    assert "alpha" not in web.get("/leaderboards/odometry").text
    web.post(f"/admin/submissions/{sub}/unhide", data={"csrf": token})
    web.post(f"/admin/submissions/{sub}/unverify", data={"csrf": token})
    tiny.rollback()
    row = tiny.get(Submission, sub)
    assert row is not None and (row.verified, row.is_baseline, row.hidden) == (False, True, False)
    events = tiny.scalars(
        select(RuleEvent.detail).where(RuleEvent.submission_id == sub, RuleEvent.kind == "moderation")
    ).all()
    assert list(events) == [
        "by root: verified=True",
        "by root: is_baseline=True",
        "by root: hidden=True",
        "by root: hidden=False",
        "by root: verified=False",
    ]
    assert web.post(f"/admin/submissions/{sub}/explode", data={"csrf": token}).status_code == 404
    assert web.post(f"/admin/submissions/{sub}/verify", data={"csrf": "stale"}).status_code == 403
    assert web.post("/admin/submissions/999999/verify", data={"csrf": token}).status_code == 404
    # `back` never leaves the admin pages.
    away = web.post(
        f"/admin/submissions/{sub}/flag",
        data={"csrf": token, "back": "https://evil.example"},
        follow_redirects=False,
    )
    assert away.headers["location"].startswith("/admin?notice=")


def test_an_admin_rescores_a_submission_or_a_track(web: Any, tiny: Session, broker: Any) -> None:
    alice = make_user(tiny, "alice")
    make_user(tiny, "root", admin=True)
    first = scored(tiny, alice, "alpha")
    second = scored(tiny, alice, "beta")
    log_in(web, "root")
    token = csrf_of(web.get("/admin").text)
    one = web.post(
        "/admin/rescore", data={"csrf": token, "submission_id": str(first)}, follow_redirects=False
    )
    assert one.status_code == 303 and "1+queued" in one.headers["location"]
    assert queued_tasks(broker) == [("scoring.score_submission", [first])]
    again = web.post("/admin/rescore", data={"csrf": token, "submission_id": str(first)})
    assert (
        again.status_code == 409
        and "is queued: only scored or failed submissions are re-scored" in again.text
    )
    # Track-wide without force: both have current results, nothing to do; with force the scored one.
    assert (
        "0+queued"
        in web.post(
            "/admin/rescore", data={"csrf": token, "track": "odometry"}, follow_redirects=False
        ).headers["location"]
    )
    forced = web.post(
        "/admin/rescore", data={"csrf": token, "track": "odometry", "force": "true"}, follow_redirects=False
    )
    assert "1+queued" in forced.headers["location"]
    assert sorted(args for _, args in queued_tasks(broker)) == [[first], [second]]
    tiny.rollback()
    kinds = tiny.scalars(select(RuleEvent.submission_id).where(RuleEvent.kind == "rescore")).all()
    assert sorted(kinds) == [first, second]
