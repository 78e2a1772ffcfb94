"""package shape: cylinder or cone, half-angle, radius profile, yarn volume (issue 6)

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-13 15:10:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0003'
down_revision: str | None = '0002'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TABLES = ("measurements", "spindle_state")


def upgrade() -> None:
    for table in TABLES:
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column('shape', sa.String(length=16), nullable=True))
            batch.add_column(sa.Column('half_angle_deg', sa.Float(), nullable=True))
            batch.add_column(sa.Column('radius_profile_mm', sa.JSON(), nullable=True))
            batch.add_column(sa.Column('yarn_volume_cm3', sa.Float(), nullable=True))


def downgrade() -> None:
    for table in TABLES:
        with op.batch_alter_table(table) as batch:
            batch.drop_column('yarn_volume_cm3')
            batch.drop_column('radius_profile_mm')
            batch.drop_column('half_angle_deg')
            batch.drop_column('shape')
