"""Rank confidence and the robustness curve in the leaderboard's read model.

`leaderboard_entries` gains the 95 % bootstrap interval of each entry's ranking metric (`ci_low`,
`ci_high`, or `ci_note` saying why there is none) and, on mapping tracks, the robustness curve.
The rows are derived data: the upgrade forgets which versions each board was built against
(`leaderboard_bases`), so the next `ensure_current` (API start-up, `serve`, `dataset load`)
rebuilds every board and fills the new columns from the stored results.

Revision ID: 0008_rank_confidence
Revises: 0007_method_citation
Create Date: 2026-12-16 19:00:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008_rank_confidence"
down_revision: str | None = "0007_method_citation"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("leaderboard_entries") as batch:
        batch.add_column(sa.Column("ci_low", sa.Float(), nullable=True))
        batch.add_column(sa.Column("ci_high", sa.Float(), nullable=True))
        batch.add_column(sa.Column("ci_note", sa.String(length=200), nullable=True))
        batch.add_column(sa.Column("robustness_curve", sa.JSON(), nullable=True))
    # Every board is rebuilt (backfilled) on the next ensure_current.
    op.execute("DELETE FROM leaderboard_bases")


def downgrade() -> None:
    with op.batch_alter_table("leaderboard_entries") as batch:
        batch.drop_column("robustness_curve")
        batch.drop_column("ci_note")
        batch.drop_column("ci_high")
        batch.drop_column("ci_low")
