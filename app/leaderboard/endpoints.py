"""/api/v1/leaderboards/{track}."""

from __future__ import annotations

import csv
import io
from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import Response

from app.accounts.dependencies import OptionalUser
from app.core.csv_cells import FormulaSafeWriter
from app.core.deps import SessionDep
from app.leaderboard import service
from app.leaderboard.schemas import LeaderboardRead, SessionLeaderboardRead

router = APIRouter(tags=["leaderboards"])


@router.get("/leaderboards/{track}", response_model=LeaderboardRead)
def read_leaderboard(
    track: str,
    db: SessionDep,
    user: OptionalUser,
    setting: Annotated[str | None, Query(description="only methods with this setting")] = None,
    mine: Annotated[bool, Query(description="also rank my unpublished entries (needs a token)")] = False,
) -> LeaderboardRead:
    """Published entries ranked per DESIGN §5 (complete first, ties to the earlier submission)."""
    return LeaderboardRead.model_validate(
        service.leaderboard(db, track, viewer=user, setting=setting, include_mine=mine)
    )


@router.get("/leaderboards/{track}/sessions/{session:path}", response_model=SessionLeaderboardRead)
def read_session_leaderboard(
    track: str, session: str, db: SessionDep, user: OptionalUser
) -> SessionLeaderboardRead:
    """The track's published entries ranked on one session (e.g. `B2_F1/2018-10-12_07-05-30`)."""
    return SessionLeaderboardRead.model_validate(service.session_leaderboard(db, track, session, viewer=user))


@router.get(
    "/leaderboards/{track}/export.csv",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}}},
)
def export_leaderboard_csv(
    track: str, db: SessionDep, user: OptionalUser, setting: Annotated[str | None, Query()] = None
) -> Response:
    """The published leaderboard as CSV: rank, method, owner, setting, complete, then every column."""
    board = service.leaderboard(db, track, viewer=user, setting=setting)
    keys = [c["key"] for c in board["columns"]]
    out = io.StringIO()
    writer = FormulaSafeWriter(csv.writer(out, lineterminator="\n"))
    writer.writerow(["rank", "submission_id", "method", "owner", "setting", "complete", *keys])
    for e in board["entries"]:
        writer.writerow(
            [
                e["rank"],
                e["submission_id"],
                e["method_name"],
                e["owner"] or "anonymous",
                e["setting"],
                e["complete"],
                *("" if e["metrics"].get(k) is None else repr(e["metrics"][k]) for k in keys),
            ]
        )
    return Response(
        out.getvalue(),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="{board["track"]}-leaderboard.csv"'},
    )
