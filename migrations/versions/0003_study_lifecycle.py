"""Study lifecycle and account management: a study is a draft until it is launched, may have a
target sample size, and an experimenter account may be disabled or carry a one-time
password-setup link (invitation or reset).

Revision ID: 0003
Revises: 0002
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TS = sa.DateTime(timezone=True)


def upgrade() -> None:
    with op.batch_alter_table("studies") as batch:
        batch.add_column(
            sa.Column("state", sa.String(length=16), server_default="launched", nullable=False)
        )
        batch.add_column(sa.Column("target_n", sa.Integer(), nullable=True))
        batch.create_check_constraint("ck_studies_state", "state IN ('draft', 'launched')")
        batch.create_check_constraint("ck_studies_target_n", "target_n IS NULL OR target_n > 0")
    with op.batch_alter_table("experimenters") as batch:
        batch.add_column(
            sa.Column("disabled", sa.Boolean(), server_default=sa.false(), nullable=False)
        )
        batch.add_column(sa.Column("setup_token_hash", sa.String(length=64), nullable=True))
        batch.add_column(sa.Column("setup_expires_at", TS, nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("experimenters") as batch:
        batch.drop_column("setup_expires_at")
        batch.drop_column("setup_token_hash")
        batch.drop_column("disabled")
    with op.batch_alter_table("studies") as batch:
        batch.drop_constraint("ck_studies_target_n", type_="check")
        batch.drop_constraint("ck_studies_state", type_="check")
        batch.drop_column("target_n")
        batch.drop_column("state")
