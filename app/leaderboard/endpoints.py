"""/api/v1/leaderboards/{track}: pages of the precomputed ranking, with ETags and CSV streaming."""

from __future__ import annotations

import csv
import io
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response, StreamingResponse

from app.accounts.dependencies import OptionalUser
from app.core.csv_cells import FormulaSafeWriter
from app.core.deps import SessionDep, db_slot_context, get_database
from app.core.http import public_json
from app.leaderboard import service
from app.leaderboard.schemas import LeaderboardRead, SessionLeaderboardRead

router = APIRouter(tags=["leaderboards"])

DEFAULT_PAGE = 100
MAX_PAGE = 1000
CSV_PAGE = 1000

Limit = Annotated[int, Query(ge=1, le=MAX_PAGE, description="entries per page")]
Offset = Annotated[int, Query(ge=0, le=10_000_000, description="entries to skip (in the order shown)")]
Sort = Annotated[
    str | None,
    Query(
        max_length=50,
        description="order by rank (default), method, setting, runtime, date or a column key; "
        "entries without a value come last, ties in rank order",
    ),
]
Order = Annotated[
    str | None,
    Query(
        max_length=4, description="asc or desc (default: better first for a metric, newest first for date)"
    ),
]


@router.get("/leaderboards/{track}", response_model=LeaderboardRead)
def read_leaderboard(
    request: Request,
    track: str,
    db: SessionDep,
    user: OptionalUser,
    setting: Annotated[
        str | None, Query(max_length=100, description="only methods with this setting")
    ] = None,
    mine: Annotated[bool, Query(description="also rank my unpublished entries (needs a token)")] = False,
    limit: Limit = DEFAULT_PAGE,
    offset: Offset = 0,
    sort: Sort = None,
    order: Order = None,
) -> Response:
    """Published entries ranked per DESIGN §5 (complete first, ties to the earlier submission), one
    page at a time (`total` says how many there are), in rank order or sorted by a column (each
    entry keeps its rank). Answers `If-None-Match` with 304."""
    return public_json(
        request,
        lambda: LeaderboardRead.model_validate(
            service.leaderboard(
                db,
                track,
                viewer=user,
                setting=setting,
                include_mine=mine,
                limit=limit,
                offset=offset,
                sort=sort,
                order=order,
            )
        ),
        public=user is None and not mine,
    )


@router.get("/leaderboards/{track}/sessions/{session:path}", response_model=SessionLeaderboardRead)
def read_session_leaderboard(
    request: Request,
    track: str,
    session: str,
    db: SessionDep,
    user: OptionalUser,
    limit: Limit = DEFAULT_PAGE,
    offset: Offset = 0,
    sort: Sort = None,
    order: Order = None,
) -> Response:
    """The track's published entries ranked on one session (e.g. `B2_F1/2018-10-12_07-05-30`),
    sortable like the track's board."""
    return public_json(
        request,
        lambda: SessionLeaderboardRead.model_validate(
            service.session_leaderboard(
                db, track, session, viewer=user, limit=limit, offset=offset, sort=sort, order=order
            )
        ),
        public=user is None,
    )


def _csv_lines(rows: list[list[Any]]) -> str:
    """CSV text of `rows`; a cell that a spreadsheet would run as a formula is neutralised."""
    out = io.StringIO()
    FormulaSafeWriter(csv.writer(out, lineterminator="\n")).writerows(rows)
    return out.getvalue()


def _csv_row(entry: dict[str, Any], keys: list[str]) -> list[Any]:
    metrics = entry["metrics"]
    return [
        entry["rank"],
        entry["submission_id"],
        entry["method_name"],
        entry["owner"] or "anonymous",
        entry["setting"],
        entry["complete"],
        *("" if metrics.get(k) is None else repr(metrics[k]) for k in keys),
        *("" if entry[k] is None else repr(entry[k]) for k in ("ci_low", "ci_high")),
        entry["tied_with_above"],
    ]


@router.get(
    "/leaderboards/{track}/export.csv",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}}},
)
def export_leaderboard_csv(
    request: Request,
    track: str,
    db: SessionDep,
    user: OptionalUser,
    setting: Annotated[str | None, Query(max_length=100)] = None,
) -> StreamingResponse:
    """The whole published leaderboard as CSV (rank, method, owner, setting, complete, then every
    column, then the rank interval of the ranking metric and the tie mark), streamed a page at a
    time: each page is read in a short session of its own."""
    head = service.leaderboard(db, track, viewer=user, setting=setting, limit=1)
    keys = [c["key"] for c in head["columns"]]
    database = get_database(request)

    def page(offset: int) -> list[dict[str, Any]]:
        # `user` is detached from the request's closed session; only its loaded id and role are read.
        with database.session() as page_db:
            entries: list[dict[str, Any]] = service.leaderboard(
                page_db, track, viewer=user, setting=setting, limit=CSV_PAGE, offset=offset
            )["entries"]
            return entries

    async def body() -> AsyncIterator[str]:
        yield _csv_lines(
            [
                [
                    "rank",
                    "submission_id",
                    "method",
                    "owner",
                    "setting",
                    "complete",
                    *keys,
                    "ci_low",
                    "ci_high",
                    "tied_with_above",
                ]
            ]
        )
        offset = 0
        while True:
            async with db_slot_context(request):
                entries = await run_in_threadpool(page, offset)
            if not entries:
                return
            yield _csv_lines([_csv_row(e, keys) for e in entries])
            if len(entries) < CSV_PAGE:
                return
            offset += len(entries)

    return StreamingResponse(
        body(),
        media_type="text/csv",
        headers={
            "Content-Disposition": f'attachment; filename="{head["track"]}-leaderboard.csv"',
            "Cache-Control": "public, max-age=10" if user is None else "private, no-cache",
        },
    )
