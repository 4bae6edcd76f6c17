"""Public pages: home, leaderboards (per track and per session), status and metric definitions."""

from __future__ import annotations

from functools import lru_cache
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import HTMLResponse, Response
from markdown_it import MarkdownIt

from app.benchmarks.endpoints import benchmark_read
from app.benchmarks.exceptions import NoBenchmark
from app.core.deps import SessionDep, SettingsDep
from app.core.http import public_page
from app.leaderboard import service as leaderboards
from app.models import utcnow
from app.operations import service as operations
from app.pages.robustness import robustness_figure
from app.pages.tables import PAGE_SIZE, page_offset, table_view
from app.pages.web import ROOT, PageUser, WebSessionDep, render
from app.submissions import views as submission_views

router = APIRouter(include_in_schema=False)

TOP_ENTRIES_ON_HOME = 3
METRIC_DOCS = (
    ROOT / "docs" / "metrics.md",
    ROOT / "docs" / "metrics-placerec.md",
    ROOT / "docs" / "metrics-ranking.md",
)


@router.get("/", response_class=HTMLResponse)
def home(request: Request, db: SessionDep, user: PageUser, _: WebSessionDep) -> HTMLResponse:
    """What the benchmark is, its sessions (the paper's Table I), the tracks with their leaders."""
    try:
        benchmark = benchmark_read(db)
    except NoBenchmark:
        return render(request, "home.html", {"benchmark": None}, user=user)
    boards = {
        t.name: leaderboards.leaderboard(db, t.name, viewer=user, limit=TOP_ENTRIES_ON_HOME)
        for t in benchmark.tracks
    }
    by_location: dict[str, list[Any]] = {}
    for session in benchmark.sessions:
        by_location.setdefault(session.location, []).append(session)
    return render(
        request,
        "home.html",
        {
            "benchmark": benchmark,
            "by_location": by_location,
            "boards": boards,
            "top": TOP_ENTRIES_ON_HOME,
            "gt_version": benchmark.gt_version,
        },
        user=user,
    )


@router.get("/leaderboards/{track}", response_class=HTMLResponse)
def leaderboard_page(
    request: Request,
    track: str,
    db: SessionDep,
    user: PageUser,
    _: WebSessionDep,
    sort: Annotated[str | None, Query(max_length=50)] = None,
    order: Annotated[str | None, Query(max_length=4)] = None,
    setting: Annotated[str | None, Query(max_length=100)] = None,
    page: Annotated[int, Query(ge=1, le=100_000)] = 1,
) -> Response:
    """A track's ranking, sortable by any column and filtered by setting through the URL; the
    service sorts and cuts the page, the ranks stay the board's. Anonymous views are shared
    through the micro-cache (`public_page`)."""
    setting = setting or None

    def page_html() -> Response:
        board = leaderboards.leaderboard(
            db,
            track,
            viewer=user,
            setting=setting,
            sort=sort,
            order=order,
            limit=PAGE_SIZE,
            offset=page_offset(page),
        )
        settings_seen = set(leaderboards.leaderboard_settings(db, track)) | ({setting} if setting else set())
        robustness_plot = robustness_figure(
            leaderboards.robustness_curves(db, track, viewer=user, setting=setting)
        )
        return render(
            request,
            "leaderboard.html",
            {
                "board": board,
                "view": table_view(board, page),
                "setting": setting,
                "settings_seen": sorted(settings_seen),
                "gt_version": board["gt_version"],
                "session_name": None,
                "robustness_plot": robustness_plot,
            },
            user=user,
        )

    return public_page(request, page_html)


@router.get("/leaderboards/{track}/sessions/{session:path}", response_class=HTMLResponse)
def session_leaderboard_page(
    request: Request,
    track: str,
    session: str,
    db: SessionDep,
    user: PageUser,
    _: WebSessionDep,
    sort: Annotated[str | None, Query(max_length=50)] = None,
    order: Annotated[str | None, Query(max_length=4)] = None,
    page: Annotated[int, Query(ge=1, le=100_000)] = 1,
) -> Response:
    """One session's ranking within a track (anonymous views shared like the track's board)."""

    def page_html() -> Response:
        board = leaderboards.session_leaderboard(
            db, track, session, viewer=user, sort=sort, order=order, limit=PAGE_SIZE, offset=page_offset(page)
        )
        facts = {s.name: s for s in benchmark_read(db).sessions}
        return render(
            request,
            "leaderboard.html",
            {
                "board": board,
                "view": table_view(board, page),
                "setting": None,
                "settings_seen": [],
                "gt_version": board["gt_version"],
                "session_name": board["session"],
                "session_facts": [
                    facts[name] for name in (board.get("mapping_session"), board["session"]) if name in facts
                ],
            },
            user=user,
        )

    return public_page(request, page_html)


@router.get("/status", response_class=HTMLResponse)
def status_page(
    request: Request, db: SessionDep, user: PageUser, settings: SettingsDep, _: WebSessionDep
) -> HTMLResponse:
    """Submissions per status, throughput, and the workers alive (from their heartbeats)."""
    status = submission_views.queue_status(db)
    workers = operations.count_alive_workers(db, utcnow(), settings)
    return render(request, "status.html", {"status": status, "workers": workers}, user=user)


@lru_cache(maxsize=1)
def _metrics_html() -> tuple[str, ...]:
    # The documents are part of the release: rendered once per process. Raw HTML in them is not
    # passed through (`html=False`), so the page can never carry markup the renderer did not make.
    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    return tuple(md.render(path.read_text(encoding="utf-8")) for path in METRIC_DOCS if path.is_file())


@router.get("/metrics", response_class=HTMLResponse)
def metrics_page(request: Request, user: PageUser, _: WebSessionDep) -> HTMLResponse:
    """Every metric's definition (docs/metrics*.md) and how to reproduce a number."""
    return render(request, "metrics.html", {"documents": _metrics_html()}, user=user)
