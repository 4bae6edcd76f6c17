"""Stored figures per session result (`result_figures`), replacing the unused single
`session_results.plot_file_id`.

Revision ID: 0006_figures
Revises: 0005_read_model
Create Date: 2026-12-16 18:30:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006_figures"
down_revision: str | None = "0005_read_model"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "result_figures",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("session_result_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=32), nullable=False),
        sa.Column("file_id", sa.Integer(), nullable=False),
        sa.Column("width_px", sa.Integer(), nullable=False),
        sa.Column("height_px", sa.Integer(), nullable=False),
        sa.Column("size_bytes", sa.Integer(), nullable=False),
        sa.Column("sha256", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["file_id"], ["stored_files.id"], name=op.f("fk_result_figures_file_id_stored_files")
        ),
        sa.ForeignKeyConstraint(
            ["session_result_id"],
            ["session_results.id"],
            name=op.f("fk_result_figures_session_result_id_session_results"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_result_figures")),
        sa.UniqueConstraint("session_result_id", "name", name=op.f("uq_result_figures_session_result_id_name")),
    )
    with op.batch_alter_table("result_figures", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_result_figures_session_result_id"), ["session_result_id"], unique=False
        )
    # Never written by any release: dropping it loses nothing.
    with op.batch_alter_table("session_results", schema=None) as batch_op:
        batch_op.drop_constraint("fk_session_results_plot_file_id_stored_files", type_="foreignkey")
        batch_op.drop_column("plot_file_id")


def downgrade() -> None:
    with op.batch_alter_table("session_results", schema=None) as batch_op:
        batch_op.add_column(sa.Column("plot_file_id", sa.Integer(), nullable=True))
        batch_op.create_foreign_key(
            "fk_session_results_plot_file_id_stored_files", "stored_files", ["plot_file_id"], ["id"]
        )
    with op.batch_alter_table("result_figures", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_result_figures_session_result_id"))
    op.drop_table("result_figures")
