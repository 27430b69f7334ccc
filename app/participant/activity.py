"""Activity records of page views: a participant seen recently keeps counting towards the
balance (see :func:`app.participant.participation.is_abandoned`)."""

from __future__ import annotations

from datetime import datetime, timedelta

from sqlalchemy import update
from sqlalchemy.orm import Session

from app.storage.models import Participant, table_of, utcnow
from app.study.study_file import StudyConfig

# A page view records activity only when the last record is older than this (or than a
# tenth of the study's abandonment timeout, when that is shorter): every answer and step change
# records it anyway, so reading a page rarely needs a write transaction.
TOUCH_EVERY = timedelta(seconds=30)


def needs_touch(participant: Participant, config: StudyConfig, now: datetime) -> bool:
    """Whether a page view of ``participant`` should record activity (see TOUCH_EVERY)."""
    every = min(TOUCH_EVERY, timedelta(minutes=config.abandonment_timeout_minutes) / 10)
    return participant.last_seen_at < now - every


def touch(session: Session, participant: Participant) -> None:
    """Record activity (keeps an in-progress session from counting as abandoned).

    A blind ``UPDATE`` of the one column in the caller's write transaction: ``participant``
    may come from an earlier read-only session."""
    now = utcnow()
    session.connection().execute(
        update(table_of(Participant))
        .where(table_of(Participant).c.id == participant.id)
        .values(last_seen_at=now)
    )
    participant.last_seen_at = now
