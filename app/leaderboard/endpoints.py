"""/api/v1/leaderboards/{track}."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from app.accounts.dependencies import OptionalUser
from app.core.deps import SessionDep
from app.leaderboard import service
from app.leaderboard.schemas import LeaderboardRead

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
