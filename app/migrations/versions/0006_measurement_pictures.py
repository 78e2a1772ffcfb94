"""the annotated picture of an ad-hoc measurement stored under a spindle (issue 16)

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-18 01:00:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0006'
down_revision: str | None = '0005'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # A new table only: every stored row stays.
    op.create_table('measurement_pictures',
    sa.Column('measurement_id', sa.Integer(), nullable=False),
    sa.Column('media_type', sa.String(length=32), nullable=False),
    sa.Column('width', sa.Integer(), nullable=False),
    sa.Column('height', sa.Integer(), nullable=False),
    sa.Column('data', sa.LargeBinary(), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['measurement_id'], ['measurements.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('measurement_id')
    )
    op.create_index(op.f('ix_measurement_pictures_created_at'), 'measurement_pictures', ['created_at'],
                    unique=False)


def downgrade() -> None:
    op.drop_index(op.f('ix_measurement_pictures_created_at'), table_name='measurement_pictures')
    op.drop_table('measurement_pictures')
