"""The web pages in a real browser: Debian's chromium driven by Playwright against a real API process.

Never `playwright install` (it downloads a browser): the tests use /usr/bin/chromium (`make install`
installs it when run as root, as CI does) and fail, saying how to install it, when it is missing.
axe-core (npm, installed by `make install` into .venv/axe) is injected into every page and must
report no serious or critical violation. Screenshots at laptop and phone widths are written to
docs/screenshots/ (committed, shown in the README).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from app.core.db import Database
from app.submissions.scoring import score_submission
from tests.e2e.procs import ROOT
from tests.e2e.stack import Stack, prepare_database, service_env
from tests.service_helpers import TEST_SESSIONS, make_user, submit, trajectory_archive

CHROMIUM = Path(os.environ.get("CHROMIUM", "/usr/bin/chromium"))
AXE_JS = Path(os.environ.get("AXE_JS", ROOT / ".venv" / "axe" / "node_modules" / "axe-core" / "axe.min.js"))
SCREENSHOTS = ROOT / "docs" / "screenshots"
LAPTOP = {"width": 1280, "height": 800}
PHONE = {"width": 390, "height": 844}
XSS = "<script>alert(1)</script>"

AXE_RUN = """async () => {
  const result = await axe.run(document, {resultTypes: ["violations"]});
  return result.violations.map(v => ({
    id: v.id, impact: v.impact, help: v.help, nodes: v.nodes.map(n => n.target.join(" "))
  }));
}"""


def _require_tools() -> None:
    if not CHROMIUM.is_file():
        pytest.fail(
            f"{CHROMIUM} is missing: install Debian's chromium (`sudo apt-get install -y chromium`, or "
            "`make install` as root); never `playwright install`"
        )
    if not AXE_JS.is_file():
        pytest.fail(f"{AXE_JS} is missing: run `make install` (it runs `npm install axe-core@4`)")


ENTRIES = (
    # (method, setting, runtime_s, scale of the estimate: 1.0 is exact, so it ranks first)
    ("wheel-odometry baseline", "+wheel", 0.001, 1.05),
    ("StereoVO", "stereo", 0.04, 1.01),
    ("MonoVIO", "mono+IMU", 0.02, 1.002),
    (XSS, "mono", 1.5, 1.03),
)


@pytest.fixture
def site(pg_url: str, redis_broker: str, tmp_path: Path) -> Iterator[Stack]:
    """A real `drivebench api` process over a PostgreSQL database with four scored, published entries."""
    _require_tools()
    prepare_database(pg_url, tmp_path / "bench")
    database = Database(pg_url)
    try:
        with database.session() as db:
            owner = make_user(db, "carla")
            for method, setting, runtime_s, scale in ENTRIES:
                sub = submit(
                    db,
                    owner,
                    trajectory_archive(TEST_SESSIONS, scale=scale),
                    method=method,
                    setting=setting,
                    runtime_s=runtime_s,
                    hardware="i7-8700, 1 core",
                )
                assert score_submission(db, sub.id, worker_id="w").action == "scored"
                sub.published = True
                sub.is_baseline = method.endswith("baseline")
                db.commit()
    finally:
        database.dispose()
    stack = Stack(env=service_env(pg_url, redis_broker, tmp_path / "data"), log_dir=tmp_path / "logs")
    try:
        stack.start_api()
        yield stack
    finally:
        stack.stop()


@pytest.fixture
def browser() -> Iterator[Any]:
    _require_tools()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(
            executable_path=str(CHROMIUM),
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"],
        )
        try:
            yield chromium
        finally:
            chromium.close()


def _context(browser: Any, viewport: dict[str, int]) -> Any:
    context = browser.new_context(viewport=viewport, device_scale_factor=1)
    # An init script is injected by the browser itself, so the pages' CSP (no inline script) stays on.
    context.add_init_script(path=str(AXE_JS))
    return context


def _watch(page: Any) -> list[str]:
    """Console errors of `page` (a CSP violation, a missing stylesheet) collected as they happen."""
    errors: list[str] = []
    page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    return errors


def _check_accessibility(page: Any) -> None:
    violations = page.evaluate(AXE_RUN)
    serious = [v for v in violations if v["impact"] in ("serious", "critical")]
    assert not serious, f"axe on {page.url}: {serious}"


LOAD_LAZY_IMAGES = """async () => {
    const images = [...document.images];
    images.forEach((img) => { img.loading = "eager"; });
    await Promise.all(images.map((img) => img.complete ? null : new Promise((done) => {
        img.addEventListener("load", done, { once: true });
        img.addEventListener("error", done, { once: true });
    })));
    await Promise.all(images.map((img) => img.decode().catch(() => null)));
    await new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)));
}"""
"""A full-page screenshot shows what is below the fold: lazy images are loaded first."""


def _shoot(page: Any, name: str, width: str, *, full_page: bool = False) -> None:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    if full_page:
        page.evaluate(LOAD_LAZY_IMAGES)
    page.screenshot(path=str(SCREENSHOTS / f"{name}-{width}.png"), full_page=full_page)


def _methods(page: Any) -> list[str]:
    return [text.strip() for text in page.locator("table.board td.method .name").all_inner_texts()]


PAGES = (
    ("home", "/"),
    ("leaderboard", "/leaderboards/odometry"),
    ("session", f"/leaderboards/odometry/sessions/{TEST_SESSIONS[0]}"),
    ("metrics", "/metrics"),
    ("status", "/status"),
    ("login", "/account/login"),
    ("register", "/account/register"),
)


@pytest.mark.services
@pytest.mark.parametrize("width", ["laptop", "phone"])
def test_every_public_page_is_accessible_and_clean_in_chromium(site: Stack, browser: Any, width: str) -> None:
    context = _context(browser, LAPTOP if width == "laptop" else PHONE)
    try:
        page = context.new_page()
        errors = _watch(page)
        for name, path in PAGES:
            response = page.goto(site.url + path)
            assert response is not None and response.status == 200, path
            # The stylesheet applied (the header's background comes from it), no console error.
            background = page.evaluate(
                "getComputedStyle(document.querySelector('header.site')).backgroundColor"
            )
            assert background == "rgb(20, 33, 61)", path
            _check_accessibility(page)
            if name != "session":
                _shoot(page, name, width)
        if width == "phone":
            # The page itself never scrolls sideways: wide tables scroll inside their wrapper.
            page.goto(site.url + "/leaderboards/odometry")
            assert page.evaluate("document.documentElement.scrollWidth") <= PHONE["width"]
            wrap = page.locator(".table-wrap").first
            assert wrap.evaluate("el => el.scrollWidth > el.clientWidth")
        assert errors == []
    finally:
        context.close()


@pytest.mark.services
def test_register_log_in_browse_sort_filter_and_log_out(site: Stack, browser: Any) -> None:
    context = _context(browser, LAPTOP)
    try:
        page = context.new_page()
        errors = _watch(page)
        page.goto(site.url + "/")
        page.get_by_role("link", name="Register").first.click()
        page.get_by_label("User name").fill("dora")
        page.get_by_label("E-mail").fill("dora@example.org")
        page.get_by_label("Password").fill("a long enough password")
        page.get_by_role("button", name="Create account").click()
        page.wait_for_url(re.compile(r"/account$"))
        assert page.get_by_text("Logged in as").is_visible()
        _check_accessibility(page)
        _shoot(page, "account", "laptop")

        # Log out, then log in again with the new account.
        page.get_by_role("button", name="Log out").click()
        page.wait_for_url(site.url + "/")
        assert page.get_by_role("link", name="Log in", exact=True).is_visible()
        page.goto(site.url + "/account")
        page.wait_for_url(re.compile(r"/account/login\?next=/account$"))
        page.get_by_label("User name or e-mail").fill("dora")
        page.get_by_label("Password").fill("a long enough password")
        page.get_by_role("button", name="Log in").click()
        page.wait_for_url(re.compile(r"/account$"))

        # The leaderboard: ranked by t_err (the exact estimate first), the method named like a script
        # shown as text (no script ran: no dialog, no console error).
        page.on("dialog", lambda dialog: errors.append(f"dialog: {dialog.message}"))
        page.goto(site.url + "/leaderboards/odometry")
        ranked = _methods(page)
        assert ranked[0] == "MonoVIO" and ranked[-1] == "wheel-odometry baseline"
        assert XSS in ranked
        assert page.locator("table.board .badge.baseline").count() == 1

        # Sort by runtime (fastest first) by clicking its header, then descending by clicking again.
        page.get_by_role("link", name=re.compile(r"^Runtime")).click()
        page.wait_for_url(re.compile(r"sort=runtime"))
        assert _methods(page) == ["wheel-odometry baseline", "MonoVIO", "StereoVO", XSS]
        page.get_by_role("link", name=re.compile(r"^Runtime")).click()
        page.wait_for_url(re.compile(r"order=desc"))
        assert _methods(page)[0] == XSS

        # Filter by setting with the form.
        page.get_by_label("Setting").select_option("stereo")
        page.get_by_role("button", name="Filter").click()
        page.wait_for_url(re.compile(r"setting=stereo"))
        assert _methods(page) == ["StereoVO"]
        _check_accessibility(page)

        # API tokens: created, shown once.
        page.goto(site.url + "/account/tokens")
        page.get_by_label("Name").fill("laptop")
        page.get_by_role("button", name="Create a token").click()
        assert page.locator("#new-token").inner_text().startswith("dbk_")
        _check_accessibility(page)
        page.goto(site.url + "/account/tokens")
        assert page.locator("#new-token").count() == 0

        page.get_by_role("button", name="Log out").click()
        page.wait_for_url(site.url + "/")
        page.goto(site.url + "/account")
        page.wait_for_url(re.compile(r"/account/login"))
        assert errors == []
    finally:
        context.close()


@pytest.mark.services
def test_upload_through_the_form_watch_it_scored_publish_and_see_it_ranked(site: Stack, browser: Any) -> None:
    from playwright.sync_api import expect

    site.start_worker("pages-worker@e2e")
    context = _context(browser, LAPTOP)
    try:
        page = context.new_page()
        errors = _watch(page)
        page.goto(site.url + "/account/login?next=/submit")
        page.get_by_label("User name or e-mail").fill("alice")
        page.get_by_label("Password").fill("correct horse battery staple")
        page.get_by_role("button", name="Log in").click()
        page.wait_for_url(re.compile(r"/submit$"))
        _check_accessibility(page)
        _shoot(page, "submit", "laptop")

        page.get_by_label("Track", exact=True).select_option("odometry")
        page.locator("#method_name").fill("FormVO")
        page.locator("#setting").fill("mono")
        page.get_by_label("Runtime per frame in seconds").fill("0.03")
        archive = trajectory_archive(TEST_SESSIONS, scale=1.0005)
        page.get_by_label("Results file").set_input_files(
            files=[{"name": "results.zip", "mimeType": "application/zip", "buffer": archive}]
        )
        page.get_by_role("button", name="Upload").click()
        page.wait_for_url(re.compile(r"/submissions/\d+$"))
        # The page reloads itself (meta refresh) until the worker has scored the upload.
        expect(page.locator("#status")).to_have_text("scored", timeout=120_000)
        assert page.locator('meta[http-equiv="refresh"]').count() == 0
        # The worker drew the plots after scoring; the page shows them and they load. Both test
        # sessions' ground truth is hidden: error and drift figures only, no path.
        plots = page.locator(".figures img")
        assert plots.count() == 4
        assert page.locator('.figures img[alt^="Top-down"]').count() == 0
        for k in range(plots.count()):
            img = plots.nth(k)
            assert img.get_attribute("loading") == "lazy" and img.get_attribute("width") == "640"
            assert TEST_SESSIONS[0] in (img.get_attribute("alt") or "") or TEST_SESSIONS[1] in (
                img.get_attribute("alt") or ""
            )
            img.scroll_into_view_if_needed()
            expect(img).to_have_js_property("complete", True)
            assert img.evaluate("el => el.naturalWidth") == 640
        page.evaluate("window.scrollTo(0, 0)")
        _check_accessibility(page)
        _shoot(page, "submission", "laptop")

        page.get_by_role("button", name="Publish").click()
        page.wait_for_url(re.compile(r"/account$"))
        page.goto(site.url + "/leaderboards/odometry")
        assert _methods(page)[0] == "FormVO"  # the most accurate estimate ranks first
        page.set_viewport_size(PHONE)
        page.goto(site.url + "/submit")
        _shoot(page, "submit", "phone")
        assert errors == []
    finally:
        context.close()


@pytest.mark.services
def test_method_page_from_the_board_with_bibtex_then_an_admin_verifies_the_entry(
    site: Stack, browser: Any, pg_url: str
) -> None:
    """Open a method page from the board, see and copy its BibTeX; an admin verifies the entry on
    the admin page and the badge appears on the board. axe and html5lib strict on both new pages."""
    import html5lib
    from playwright.sync_api import expect

    from app.accounts.service import create_user

    database = Database(pg_url)
    try:
        with database.session() as db:
            create_user(db, "root", "root@example.org", "correct horse battery staple", admin=True)
    finally:
        database.dispose()

    def strict(page: Any, path: str) -> None:
        html5lib.HTMLParser(strict=True).parse(page.request.get(site.url + path).text())

    context = _context(browser, LAPTOP)
    context.grant_permissions(["clipboard-read", "clipboard-write"], origin=site.url)
    try:
        page = context.new_page()
        errors = _watch(page)
        page.goto(site.url + "/leaderboards/odometry")
        page.get_by_role("link", name="MonoVIO", exact=True).click()
        page.wait_for_url(re.compile(r"/methods/\d+$"))
        method_path = page.url.removeprefix(site.url)
        expect(page.get_by_role("heading", level=1)).to_have_text("Method: MonoVIO")
        bibtex = page.locator("#bibtex").inner_text()
        assert bibtex.startswith("@misc{drivebench") and "title = {MonoVIO}" in bibtex
        assert page.get_by_role("cell", name=re.compile(r"^1 of 4$")).count() == 1  # first of the four
        page.get_by_role("button", name="Copy BibTeX").click()
        expect(page.locator(".copy-status")).to_have_text("Copied.")
        assert page.evaluate("navigator.clipboard.readText()") == bibtex
        _check_accessibility(page)
        strict(page, method_path)
        _shoot(page, "method", "laptop", full_page=True)
        page.set_viewport_size(PHONE)
        page.goto(site.url + method_path)
        assert page.evaluate("document.documentElement.scrollWidth") <= PHONE["width"]
        _check_accessibility(page)
        _shoot(page, "method", "phone")
        page.set_viewport_size(LAPTOP)

        # The admin: log in, verify MonoVIO's entry on the admin page, see the badge on the board.
        page.goto(site.url + "/account/login?next=/admin")
        page.get_by_label("User name or e-mail").fill("root")
        page.get_by_label("Password").fill("correct horse battery staple")
        page.get_by_role("button", name="Log in").click()
        page.wait_for_url(re.compile(r"/admin$"))
        _check_accessibility(page)
        strict(page, "/admin")
        row = page.locator("table.admin tr", has=page.get_by_role("link", name="MonoVIO", exact=True))
        submission_id = row.locator("td").first.inner_text().strip()
        row.get_by_role("button", name=f"verify submission {submission_id}", exact=True).click()
        page.wait_for_url(re.compile(r"notice="))
        expect(page.locator("#notice")).to_have_text(f"submission {submission_id} verified")
        _shoot(page, "admin", "laptop")
        page.goto(site.url + "/leaderboards/odometry")
        board_row = page.locator(
            "table.board tbody tr", has=page.get_by_role("link", name="MonoVIO", exact=True)
        )
        expect(board_row.locator(".badge.verified")).to_have_text("verified")
        assert page.locator("table.board .badge.verified").count() == 1
        page.set_viewport_size(PHONE)
        page.goto(site.url + "/admin")
        _check_accessibility(page)
        _shoot(page, "admin", "phone")
        page.set_viewport_size(LAPTOP)

        # The owner gives the method a citation of its own on "my methods"; the page shows it.
        page.get_by_role("button", name="Log out").click()
        page.wait_for_url(site.url + "/")
        page.goto(site.url + "/account/login?next=/account/methods")
        page.get_by_label("User name or e-mail").fill("carla")
        page.get_by_label("Password").fill("password-123")
        page.get_by_role("button", name="Log in").click()
        page.wait_for_url(re.compile(r"/account/methods$"))
        _check_accessibility(page)
        strict(page, "/account/methods")
        own = "@inproceedings{carla2026monovio,\n  title = {{MonoVIO}: planar VIO},\n  year = 2026\n}"
        section = page.locator(
            "section.method-edit", has=page.get_by_role("link", name="MonoVIO", exact=True)
        )
        section.get_by_label("BibTeX").fill("@article{broken, title = {open")
        section.get_by_role("button", name="Save MonoVIO").click()
        expect(page.locator("#form-error")).to_contain_text("a '{' is never closed")
        # The refusal is a 422 page, which the browser logs; nothing else may be logged.
        refused = [e for e in errors if "status of 422" in e]
        assert len(refused) == 1
        errors.remove(refused[0])
        section = page.locator(
            "section.method-edit", has=page.get_by_role("link", name="MonoVIO", exact=True)
        )
        section.get_by_label("BibTeX").fill(own)
        section.get_by_role("button", name="Save MonoVIO").click()
        page.wait_for_url(re.compile(r"saved="))
        page.goto(site.url + method_path)
        assert page.locator("#bibtex").inner_text() == own
        assert errors == []
    finally:
        context.close()
