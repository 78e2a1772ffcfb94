"""the loom's state from the MES, and detected bobbin changes with their evidence (issue 12)

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-15 22:15:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0005'
down_revision: str | None = '0004'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # New tables only: every stored row stays.
    op.create_table('machine_states',
    sa.Column('machine_id', sa.String(length=64), nullable=False),
    sa.Column('state', sa.String(length=16), nullable=False),
    sa.Column('since', sa.DateTime(timezone=True), nullable=False),
    sa.Column('reported_at', sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['machine_id'], ['machines.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('machine_id')
    )
    op.create_table('bobbin_changes',
    sa.Column('id', sa.Integer(), autoincrement=True, nullable=False),
    sa.Column('spindle_id', sa.String(length=64), nullable=False),
    sa.Column('changed_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('detected_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('evidence', sa.JSON(), nullable=False),
    sa.ForeignKeyConstraint(['spindle_id'], ['spindles.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id')
    )
    op.create_index(op.f('ix_bobbin_changes_spindle_id'), 'bobbin_changes', ['spindle_id'], unique=False)


def downgrade() -> None:
    op.drop_index(op.f('ix_bobbin_changes_spindle_id'), table_name='bobbin_changes')
    op.drop_table('bobbin_changes')
    op.drop_table('machine_states')
