"""forecast state per spindle

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-13 13:14:08.199281
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0002'
down_revision: str | None = '0001'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table('spindle_forecast',
    sa.Column('spindle_id', sa.String(length=64), nullable=False),
    sa.Column('state', sa.JSON(), nullable=False),
    sa.Column('updated_at', sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['spindle_id'], ['spindles.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('spindle_id')
    )


def downgrade() -> None:
    op.drop_table('spindle_forecast')
