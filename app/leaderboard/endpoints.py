"""/api/v1/leaderboards/{track}."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from app.accounts.dependencies import OptionalUser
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
