"""The leaderboard's read model: precomputed, indexed ranked entries per track and per session.

The rows are derived data: `drivebench serve`, the API at start-up and `dataset load` build them from
the stored results (`app.submissions.standings.ensure_current`), so upgrading fills them.

Revision ID: 0005_read_model
Revises: 0004_login_throttles
Create Date: 2026-12-16 15:51:26.253319
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005_read_model"
down_revision: str | None = "0004_login_throttles"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "leaderboard_bases",
        sa.Column("track_id", sa.Integer(), nullable=False),
        sa.Column("gt_version_id", sa.Integer(), nullable=True),
        sa.Column("scorer_version", sa.String(length=32), nullable=False),
        sa.Column("built_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["gt_version_id"],
            ["ground_truth_versions.id"],
            name=op.f("fk_leaderboard_bases_gt_version_id_ground_truth_versions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["track_id"], ["tracks.id"], name=op.f("fk_leaderboard_bases_track_id_tracks"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("track_id", name=op.f("pk_leaderboard_bases")),
    )
    op.create_table(
        "leaderboard_session_entries",
        sa.Column("submission_id", sa.Integer(), nullable=False),
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("track_id", sa.Integer(), nullable=False),
        sa.Column("incomplete", sa.Boolean(), nullable=False),
        sa.Column("missing", sa.Integer(), nullable=False),
        sa.Column("sort_value", sa.Float(), nullable=False),
        sa.Column("rank_value", sa.Float(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("columns", sa.JSON(), nullable=False),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["benchmark_sessions.id"],
            name=op.f("fk_leaderboard_session_entries_session_id_benchmark_sessions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["submission_id"],
            ["submissions.id"],
            name=op.f("fk_leaderboard_session_entries_submission_id_submissions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["track_id"],
            ["tracks.id"],
            name=op.f("fk_leaderboard_session_entries_track_id_tracks"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("submission_id", "session_id", name=op.f("pk_leaderboard_session_entries")),
    )
    with op.batch_alter_table("leaderboard_session_entries", schema=None) as batch_op:
        batch_op.create_index(
            "ix_leaderboard_session_entries_order",
            ["track_id", "session_id", "incomplete", "missing", "sort_value", "created_at", "submission_id"],
            unique=False,
        )

    op.create_table(
        "leaderboard_entries",
        sa.Column("submission_id", sa.Integer(), nullable=False),
        sa.Column("track_id", sa.Integer(), nullable=False),
        sa.Column("aggregate_id", sa.Integer(), nullable=False),
        sa.Column("gt_version_id", sa.Integer(), nullable=False),
        sa.Column("scorer_version", sa.String(length=32), nullable=False),
        sa.Column("incomplete", sa.Boolean(), nullable=False),
        sa.Column("missing", sa.Integer(), nullable=False),
        sa.Column("sort_value", sa.Float(), nullable=False),
        sa.Column("rank_value", sa.Float(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("n_sessions", sa.Integer(), nullable=False),
        sa.Column("n_failed", sa.Integer(), nullable=False),
        sa.Column("columns", sa.JSON(), nullable=False),
        sa.ForeignKeyConstraint(
            ["aggregate_id"],
            ["aggregate_results.id"],
            name=op.f("fk_leaderboard_entries_aggregate_id_aggregate_results"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["gt_version_id"],
            ["ground_truth_versions.id"],
            name=op.f("fk_leaderboard_entries_gt_version_id_ground_truth_versions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["submission_id"],
            ["submissions.id"],
            name=op.f("fk_leaderboard_entries_submission_id_submissions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["track_id"],
            ["tracks.id"],
            name=op.f("fk_leaderboard_entries_track_id_tracks"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("submission_id", name=op.f("pk_leaderboard_entries")),
    )
    with op.batch_alter_table("leaderboard_entries", schema=None) as batch_op:
        batch_op.create_index(
            "ix_leaderboard_entries_order",
            ["track_id", "incomplete", "missing", "sort_value", "created_at", "submission_id"],
            unique=False,
        )


def downgrade() -> None:
    with op.batch_alter_table("leaderboard_entries", schema=None) as batch_op:
        batch_op.drop_index("ix_leaderboard_entries_order")

    op.drop_table("leaderboard_entries")
    with op.batch_alter_table("leaderboard_session_entries", schema=None) as batch_op:
        batch_op.drop_index("ix_leaderboard_session_entries_order")

    op.drop_table("leaderboard_session_entries")
    op.drop_table("leaderboard_bases")
