"""Design groups beyond two (several stimulus pairs): the participants' group check allows
any group number from 1, and an assignment records the counts of every group.

Revision ID: 0004
Revises: 0003
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("participants") as batch:
        batch.drop_constraint("ck_participants_group", type_="check")
        batch.create_check_constraint("ck_participants_group", '"group" >= 1')
    with op.batch_alter_table("assignments") as batch:
        batch.add_column(sa.Column("counts", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("assignments") as batch:
        batch.drop_column("counts")
    with op.batch_alter_table("participants") as batch:
        batch.drop_constraint("ck_participants_group", type_="check")
        batch.create_check_constraint("ck_participants_group", '"group" IN (1, 2)')
