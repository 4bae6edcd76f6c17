"""Methods carry a BibTeX entry (the owner's citation; empty: the pages generate an @misc entry),
and submissions are indexed by finish time (the status page's throughput and median wait).

Revision ID: 0007_method_citation
Revises: 0006_figures
Create Date: 2026-12-16 18:50:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007_method_citation"
down_revision: str | None = "0006_figures"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # server_default fills existing rows: no method has a citation of its own yet.
    with op.batch_alter_table("methods", schema=None) as batch_op:
        batch_op.add_column(sa.Column("bibtex", sa.Text(), server_default="", nullable=False))
    op.create_index("ix_submissions_finished_at", "submissions", ["finished_at"], unique=False)


def downgrade() -> None:
    op.drop_index("ix_submissions_finished_at", table_name="submissions")
    with op.batch_alter_table("methods", schema=None) as batch_op:
        batch_op.drop_column("bibtex")
