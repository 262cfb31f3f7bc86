"""trial provenance: source (server | cli), code version and flat config overrides

Trials run by ``prednav trial`` / ``prednav experiment`` are recorded in the server's database
(server/history.py); ``source`` tells them from the server's own queue, ``code_version`` and
``overrides`` say what ran. Experiments get ``code_version`` too.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16 19:20:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0003'
down_revision: str | None = '0002'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table('trials', schema=None) as batch_op:
        batch_op.add_column(sa.Column('source', sa.String(length=16), server_default='server', nullable=False))
        batch_op.add_column(sa.Column('code_version', sa.String(length=100), nullable=True))
        batch_op.add_column(sa.Column('overrides', sa.JSON(), nullable=True))
    with op.batch_alter_table('experiments', schema=None) as batch_op:
        batch_op.add_column(sa.Column('code_version', sa.String(length=100), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('experiments', schema=None) as batch_op:
        batch_op.drop_column('code_version')
    with op.batch_alter_table('trials', schema=None) as batch_op:
        batch_op.drop_column('overrides')
        batch_op.drop_column('code_version')
        batch_op.drop_column('source')
