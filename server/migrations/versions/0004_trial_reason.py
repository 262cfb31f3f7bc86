"""trial reason: why a trial did not succeed (stack.runtime.outcome.FailureReason), as a column

The worker's result has carried ``reason`` inside ``metrics`` since failure reasons were added;
the column makes it a first-class field of the history (GET /api/trials, the console, CSV), and
the upgrade fills it from the rows' metrics, so older trials keep their reason.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-20 19:40:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0004'
down_revision: str | None = '0003'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table('trials', schema=None) as batch_op:
        batch_op.add_column(sa.Column('reason', sa.String(length=32), nullable=True))
    op.execute("UPDATE trials SET reason = json_extract(metrics, '$.reason') "
               "WHERE metrics IS NOT NULL AND json_valid(metrics) AND json_type(metrics, '$.reason') = 'text'")


def downgrade() -> None:
    with op.batch_alter_table('trials', schema=None) as batch_op:
        batch_op.drop_column('reason')
