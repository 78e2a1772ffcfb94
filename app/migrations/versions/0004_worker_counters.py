"""worker heartbeat counters: start time, frames handed over, frames skipped by reason, restarts (issue 13)

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-15 19:15:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0004'
down_revision: str | None = '0003'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # Added columns only: every stored heartbeat stays, with zero counters until its worker reports again.
    with op.batch_alter_table("worker_heartbeats") as batch:
        batch.add_column(sa.Column('started_at', sa.DateTime(timezone=True), nullable=True))
        batch.add_column(sa.Column('frames', sa.Integer(), nullable=False, server_default='0'))
        batch.add_column(sa.Column('skipped', sa.JSON(), nullable=True))
        batch.add_column(sa.Column('restarts', sa.Integer(), nullable=False, server_default='0'))


def downgrade() -> None:
    with op.batch_alter_table("worker_heartbeats") as batch:
        batch.drop_column('restarts')
        batch.drop_column('skipped')
        batch.drop_column('frames')
        batch.drop_column('started_at')
