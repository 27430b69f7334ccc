"""Participant sessions that hold up on Prolific: the recruiter ids as given in the link
(unless the study file keeps only their hashes), browser switches, and a record of every
play start.

Revision ID: 0005
Revises: 0004
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TS = sa.DateTime(timezone=True)
RECRUITER_COLUMNS = ("prolific_pid", "prolific_study_id", "prolific_session_id", "participant_label")


def upgrade() -> None:
    with op.batch_alter_table("participants") as batch:
        for name in RECRUITER_COLUMNS:
            batch.add_column(sa.Column(name, sa.String(length=128), nullable=True))
        batch.add_column(
            sa.Column("browser_switches", sa.Integer(), server_default="0", nullable=False)
        )
    op.create_table(
        "play_starts",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("participant_id", sa.String(length=32), nullable=False),
        sa.Column("stimulus_id", sa.String(length=64), nullable=False),
        sa.Column("step", sa.String(length=32), nullable=False),
        sa.Column("after_reload", sa.Boolean(), nullable=False),
        sa.Column("client_started_at", TS, nullable=True),
        sa.Column("received_at", TS, nullable=False),
        sa.ForeignKeyConstraint(["participant_id"], ["participants.id"], ondelete="CASCADE"),
        sa.ForeignKeyConstraint(["stimulus_id"], ["stimuli.id"]),
        sa.PrimaryKeyConstraint("id"),
    )
    op.create_index("ix_play_starts_participant_id", "play_starts", ["participant_id"])


def downgrade() -> None:
    op.drop_index("ix_play_starts_participant_id", table_name="play_starts")
    op.drop_table("play_starts")
    with op.batch_alter_table("participants") as batch:
        batch.drop_column("browser_switches")
        for name in reversed(RECRUITER_COLUMNS):
            batch.drop_column(name)
