"""Method pages and "my methods": metadata, BibTeX (checked, generated when absent), board places,
history of versions, privacy as in the API, links from the boards, strict HTML, flat query counts."""

from __future__ import annotations

import re
from html import unescape
from typing import Any

from sqlalchemy import Engine, event, select
from sqlalchemy.orm import Session

from app.models import Method, Submission
from tests.pages.conftest import csrf_of, log_in, parse_strict, scored
from tests.service_helpers import make_user, token_for

BIBTEX = (
    "@inproceedings{doe2026fast,\n  title = {Fast {VIO}},\n"
    "  author = {Doe, J. and Roe, R.},\n  year = 2026\n}"
)


def _method_id(db: Session, name: str) -> int:
    method = db.scalars(select(Method).where(Method.name == name)).one()
    return int(method.id)


def _bibtex_of(html: str) -> str:
    found = re.search(r'<pre id="bibtex"[^>]*>(.*?)</pre>', html, re.S)
    assert found, "the page has no BibTeX block"
    return unescape(found.group(1))


def test_the_board_links_the_method_page_its_paper_code_and_the_submission(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    sub = scored(tiny, alice, "alpha", paper_url="https://example.org/p", code_url="javascript:alert(1)")
    method_id = _method_id(tiny, "alpha")
    board = web.get("/leaderboards/odometry").text
    parse_strict(board)
    assert f'<a class="name" href="/methods/{method_id}">alpha</a>' in board
    assert f'href="/submissions/{sub}" aria-label="submission {sub} of alpha"' in board
    assert 'href="https://example.org/p" rel="nofollow noopener" aria-label="paper of alpha"' in board
    assert "javascript:" not in board  # a URL that is not http(s) is never a link
    api = web.get("/api/v1/leaderboards/odometry").json()["entries"][0]
    assert (api["method_id"], api["paper_url"], api["code_url"]) == (
        method_id,
        "https://example.org/p",
        "javascript:alert(1)",
    )


def test_an_anonymous_entry_links_neither_its_method_nor_its_paper(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    scored(tiny, alice, "ghost", anonymous=True, paper_url="https://example.org/p")
    board = web.get("/leaderboards/odometry").text
    assert '<span class="name">ghost</span>' in board
    assert "/methods/" not in board and "example.org" not in board
    assert web.get(f"/methods/{_method_id(tiny, 'ghost')}").status_code == 404


def test_the_method_page_shows_metadata_generated_bibtex_places_and_history(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    bob = make_user(tiny, "bob")
    scored(tiny, bob, "leader")  # same archive: the earlier upload wins the tie
    sub = scored(
        tiny,
        alice,
        "alpha",
        setting="mono+IMU",
        runtime_s=0.05,
        hardware="i7",
        paper_url="https://example.org/p",
    )
    method_id = _method_id(tiny, "alpha")
    response = web.get(f"/methods/{method_id}")
    assert response.status_code == 200, response.text
    html = response.text
    parse_strict(html)
    assert "script-src 'self'" in response.headers["content-security-policy"]
    assert '<script src="/static/copy.js?v=' in html and "<script>" not in html  # no inline script
    for fact in ("mono+IMU", "0.05 s per frame", "i7", 'id="paper-link"'):
        assert fact in html
    bibtex = _bibtex_of(html)
    assert bibtex.startswith(f"@misc{{drivebench{method_id},\n  title = {{alpha}},\n  author = {{alice}},")
    assert "url = {https://example.org/p}" in bibtex
    from app.submissions.bibtex import check_bibtex

    assert check_bibtex(bibtex) == bibtex  # the generated entry passes the owners' checker
    # Rank 2 of 2 on the odometry board, ranked by its metric, with the versions behind it.
    place = re.search(r'<td class="n">(\d+) <span class="hint">of (\d+)</span></td>', html)
    assert place and place.groups() == ("2", "2")
    assert f'<a href="/submissions/{sub}">#{sub}</a>' in html
    assert html.count("gt v1 · ") >= 2  # the board place and the history row
    assert "The authors gave no BibTeX entry" in html


def test_a_method_without_a_public_entry_is_a_404_except_to_its_owner_and_admins(
    web: Any, tiny: Session
) -> None:
    alice = make_user(tiny, "alice")
    make_user(tiny, "bob")
    make_user(tiny, "root", admin=True)
    scored(tiny, alice, "secret", published=False)
    method_id = _method_id(tiny, "secret")
    assert web.get(f"/methods/{method_id}").status_code == 404
    assert web.get("/methods/999999").status_code == 404
    log_in(web, "bob")
    assert web.get(f"/methods/{method_id}").status_code == 404
    web.cookies.clear()
    log_in(web, "alice")
    mine = web.get(f"/methods/{method_id}")
    assert mine.status_code == 200 and '<span class="badge private">private</span>' in mine.text
    assert "Edit this method" in mine.text
    web.cookies.clear()
    log_in(web, "root")
    assert web.get(f"/methods/{method_id}").status_code == 200


def test_others_see_only_the_methods_public_named_submissions(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    public = scored(tiny, alice, "alpha")
    private = scored(tiny, alice, "alpha", published=False)
    anonymous = scored(tiny, alice, "alpha", anonymous=True)
    html = web.get(f"/methods/{_method_id(tiny, 'alpha')}").text
    assert f"#{public}</a>" in html
    assert f"#{private}</a>" not in html and f"#{anonymous}</a>" not in html


def test_the_method_page_queries_do_not_grow_with_its_submissions(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")

    def queries() -> int:
        count = 0

        def counter(*_: Any) -> None:
            nonlocal count
            count += 1

        event.listen(Engine, "before_cursor_execute", counter)
        try:
            assert web.get(f"/methods/{_method_id(tiny, 'alpha')}").status_code == 200
        finally:
            event.remove(Engine, "before_cursor_execute", counter)
        return count

    scored(tiny, alice, "alpha")
    one = queries()
    for _ in range(3):
        scored(tiny, alice, "alpha")
    assert queries() == one


def test_owners_edit_metadata_and_bibtex_on_my_methods(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    scored(tiny, alice, "alpha")
    method_id = _method_id(tiny, "alpha")
    log_in(web)
    page = web.get("/account/methods")
    assert page.status_code == 200
    parse_strict(page.text)
    fields = {
        "csrf": csrf_of(page.text),
        "setting": "stereo",
        "runtime_s": "0.2",
        "hardware": "Jetson",
        "paper_url": "https://example.org/paper",
        "code_url": "",
        "description": "a <b>method</b>",
        "bibtex": BIBTEX,
    }
    saved = web.post(f"/account/methods/{method_id}", data=fields, follow_redirects=False)
    assert saved.status_code == 303, saved.text
    tiny.rollback()
    method = tiny.get(Method, method_id)
    assert method is not None
    assert (method.setting, method.runtime_s, method.hardware, method.bibtex) == (
        "stereo",
        0.2,
        "Jetson",
        BIBTEX,
    )
    html = web.get(f"/methods/{method_id}").text
    assert _bibtex_of(html) == BIBTEX and "The authors gave no BibTeX entry" not in html
    assert "a &lt;b&gt;method&lt;/b&gt;" in html
    # A refused entry: the form again, the message naming the problem, nothing saved.
    refused = web.post(
        f"/account/methods/{method_id}",
        data={**fields, "bibtex": "@article{k, title = {open"},
        follow_redirects=False,
    )
    assert refused.status_code == 422
    parse_strict(refused.text)
    assert "Not saved: bibtex: BibTeX line 1: a &#39;{&#39; is never closed" in refused.text
    assert "@article{k, title = {open" in refused.text  # what was typed is kept in the form
    tiny.rollback()
    assert tiny.get(Method, method_id).bibtex == BIBTEX  # type: ignore[union-attr]
    # Someone else's method, and a form without its token.
    bob = make_user(tiny, "bob")
    scored(tiny, bob, "beta")
    assert web.post(f"/account/methods/{_method_id(tiny, 'beta')}", data=fields).status_code == 404
    assert web.post(f"/account/methods/{method_id}", data={**fields, "csrf": "x"}).status_code == 403


def test_the_api_reads_and_checks_bibtex_like_the_form(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    scored(tiny, alice, "alpha")
    method_id = _method_id(tiny, "alpha")
    headers = token_for(tiny, alice)
    ok = web.patch(f"/api/v1/methods/{method_id}", headers=headers, json={"bibtex": BIBTEX})
    assert ok.status_code == 200 and ok.json()["bibtex"] == BIBTEX
    bad = web.patch(f"/api/v1/methods/{method_id}", headers=headers, json={"bibtex": "@string{a = {b}}"})
    assert bad.status_code == 422
    assert (
        bad.json()["detail"] == "bibtex: Value error, BibTeX line 1: @string is not a citation entry; "
        "give one @article, @inproceedings, @misc, ..."
    )
    cleared = web.patch(f"/api/v1/methods/{method_id}", headers=headers, json={"bibtex": "  "})
    assert cleared.status_code == 200 and cleared.json()["bibtex"] == ""
    assert tiny.scalars(select(Submission)).first() is not None


def test_home_submission_and_account_pages_link_the_method_page(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    sub = scored(tiny, alice, "alpha")
    ghost = scored(tiny, alice, "ghost", anonymous=True)
    method_id, ghost_id = _method_id(tiny, "alpha"), _method_id(tiny, "ghost")
    link = f'<a href="/methods/{method_id}">alpha</a>'
    home = web.get("/").text
    assert link in home and f"/methods/{ghost_id}" not in home
    assert link in web.get(f"/submissions/{sub}").text
    assert f"/methods/{ghost_id}" not in web.get(f"/submissions/{ghost}").text  # others: no link
    log_in(web)
    assert f'<a href="/methods/{ghost_id}">ghost</a>' in web.get(f"/submissions/{ghost}").text  # the owner
    assert link in web.get("/account").text


def test_the_method_page_shows_the_plots_of_its_ranked_entries_to_a_visitor(web: Any, tiny: Session) -> None:
    alice = make_user(tiny, "alice")
    sub = scored(tiny, alice, "plotted")
    page = web.get(f"/methods/{_method_id(tiny, 'plotted')}")
    assert page.status_code == 200, page.text
    document = parse_strict(page.text)
    ns = {"h": "http://www.w3.org/1999/xhtml"}
    images = document.findall(".//h:details//h:div[@class='figures']/h:figure/h:img", ns)
    # Hidden test sessions of the tiny benchmark: error and drift per session, the same as on the
    # submission page, served publicly (the entry is published) to a visitor without a cookie.
    assert len(images) == 4
    for img in images:
        assert img.get("src").startswith(f"/submissions/{sub}/figures/")
        image = web.get(img.get("src"))
        assert image.status_code == 200 and image.headers["content-type"] == "image/png"
        assert image.headers["cache-control"].startswith("public")
    # An unpublished entry is on no board: its plots are not on the method page either.
    scored(tiny, alice, "hushed", published=False)
    assert web.get(f"/methods/{_method_id(tiny, 'hushed')}").status_code == 404
