"""initial schema

Revision ID: 0001
Revises: (none)
Create Date: 2026-12-13 12:40:28.926787
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0001'
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table('machines',
    sa.Column('id', sa.String(length=64), nullable=False),
    sa.Column('row', sa.Integer(), nullable=False),
    sa.Column('column', sa.Integer(), nullable=False),
    sa.PrimaryKeyConstraint('id')
    )
    op.create_table('worker_heartbeats',
    sa.Column('worker_id', sa.String(length=64), nullable=False),
    sa.Column('reported_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('last_frame_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('camera_state', sa.String(length=32), nullable=False),
    sa.Column('queue_length', sa.Integer(), nullable=False),
    sa.Column('last_station', sa.String(length=64), nullable=True),
    sa.Column('errors', sa.JSON(), nullable=False),
    sa.PrimaryKeyConstraint('worker_id')
    )
    op.create_table('spindles',
    sa.Column('id', sa.String(length=64), nullable=False),
    sa.Column('machine_id', sa.String(length=64), nullable=False),
    sa.Column('creel_position', sa.Integer(), nullable=False),
    sa.Column('bobbin_type', sa.String(length=64), nullable=False),
    sa.Column('active', sa.Boolean(), nullable=False),
    sa.ForeignKeyConstraint(['machine_id'], ['machines.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('spindles', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_spindles_machine_id'), ['machine_id'], unique=False)

    op.create_table('measurements',
    sa.Column('id', sa.Integer(), autoincrement=True, nullable=False),
    sa.Column('client_id', sa.String(length=128), nullable=False),
    sa.Column('spindle_id', sa.String(length=64), nullable=False),
    sa.Column('measured_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('received_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('radius_mm', sa.Float(), nullable=False),
    sa.Column('core_radius_mm', sa.Float(), nullable=True),
    sa.Column('core_source', sa.String(length=16), nullable=True),
    sa.Column('margin_mm', sa.Float(), nullable=True),
    sa.Column('uncertainty_mm', sa.Float(), nullable=False),
    sa.Column('distance_mm', sa.Float(), nullable=True),
    sa.Column('flags', sa.JSON(), nullable=False),
    sa.Column('method', sa.String(length=16), nullable=False),
    sa.Column('source', sa.String(length=16), nullable=False),
    sa.Column('camera_id', sa.String(length=64), nullable=True),
    sa.Column('station', sa.String(length=64), nullable=True),
    sa.ForeignKeyConstraint(['spindle_id'], ['spindles.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('client_id')
    )
    with op.batch_alter_table('measurements', schema=None) as batch_op:
        batch_op.create_index('ix_measurements_spindle_time', ['spindle_id', 'measured_at'], unique=False)

    op.create_table('replacements',
    sa.Column('id', sa.Integer(), autoincrement=True, nullable=False),
    sa.Column('client_id', sa.String(length=128), nullable=True),
    sa.Column('spindle_id', sa.String(length=64), nullable=False),
    sa.Column('replaced_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('operator', sa.String(length=64), nullable=True),
    sa.Column('note', sa.String(length=500), nullable=True),
    sa.ForeignKeyConstraint(['spindle_id'], ['spindles.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('client_id', name='uq_replacements_client_id')
    )
    with op.batch_alter_table('replacements', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_replacements_spindle_id'), ['spindle_id'], unique=False)

    op.create_table('spindle_state',
    sa.Column('spindle_id', sa.String(length=64), nullable=False),
    sa.Column('measurement_id', sa.Integer(), nullable=False),
    sa.Column('measured_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('radius_mm', sa.Float(), nullable=False),
    sa.Column('core_radius_mm', sa.Float(), nullable=True),
    sa.Column('core_source', sa.String(length=16), nullable=True),
    sa.Column('margin_mm', sa.Float(), nullable=True),
    sa.Column('uncertainty_mm', sa.Float(), nullable=False),
    sa.Column('distance_mm', sa.Float(), nullable=True),
    sa.Column('flags', sa.JSON(), nullable=False),
    sa.Column('method', sa.String(length=16), nullable=False),
    sa.Column('source', sa.String(length=16), nullable=False),
    sa.ForeignKeyConstraint(['measurement_id'], ['measurements.id'], ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['spindle_id'], ['spindles.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('spindle_id')
    )


def downgrade() -> None:
    op.drop_table('spindle_state')
    with op.batch_alter_table('replacements', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_replacements_spindle_id'))

    op.drop_table('replacements')
    with op.batch_alter_table('measurements', schema=None) as batch_op:
        batch_op.drop_index('ix_measurements_spindle_time')

    op.drop_table('measurements')
    with op.batch_alter_table('spindles', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_spindles_machine_id'))

    op.drop_table('spindles')
    op.drop_table('worker_heartbeats')
    op.drop_table('machines')
