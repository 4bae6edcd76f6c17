"""Migration 0008_rank_confidence adds the interval columns to a read model that already holds
rows, and the next `ensure_current` backfills them (the upgrade marks every board stale)."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import text

from app.core import migrations
from app.core.db import Database
from app.models import LeaderboardEntry
from app.submissions import standings
from app.submissions.scoring import score_submission
from tests.service_helpers import load_tiny, make_user, submit, trajectory_archive


def test_upgrading_a_filled_read_model_backfills_the_intervals(
    db_url: str, database: Database, tmp_path: Path
) -> None:
    with database.session() as db:
        load_tiny(db, tmp_path / "bench")
        sub = submit(db, make_user(db), trajectory_archive(), track="mapping")
        assert score_submission(db, sub.id, worker_id="w").action == "scored"
        db.commit()
        submission_id = sub.id
        expected = db.get(LeaderboardEntry, submission_id)
        assert expected is not None and expected.ci_low is not None
        interval = (expected.ci_low, expected.ci_high)
    database.dispose()

    migrations.downgrade(db_url, "0007_method_citation")
    migrations.upgrade(db_url)

    with database.session() as db:
        row = db.execute(
            text("SELECT ci_low, ci_high FROM leaderboard_entries WHERE submission_id = :id"),
            {"id": submission_id},
        ).one()
        assert tuple(row) == (None, None)  # the rows survived the upgrade, without intervals
        assert {t.name for t in standings.stale_tracks(db)} == {"odometry", "mapping", "place-recognition"}
        assert set(standings.ensure_current(db)) == {"odometry", "mapping", "place-recognition"}
        db.commit()
        entry = db.get(LeaderboardEntry, submission_id)
        assert entry is not None and (entry.ci_low, entry.ci_high) == interval
