"""Methods declare whether they are monocular (scale-free): mapping tracks then align with Sim(3).

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-14 17:50:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # server_default fills existing rows (every method so far is taken as not monocular).
    with op.batch_alter_table("methods", schema=None) as batch_op:
        batch_op.add_column(sa.Column("monocular", sa.Boolean(), server_default=sa.false(), nullable=False))


def downgrade() -> None:
    with op.batch_alter_table("methods", schema=None) as batch_op:
        batch_op.drop_column("monocular")
