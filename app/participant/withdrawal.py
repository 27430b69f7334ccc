"""A participant stopping of their own accord (the "Stop taking part" link on every page)."""

from __future__ import annotations

from sqlalchemy.orm import Session

from app.storage.models import Participant, utcnow
from app.study.exits import WITHDRAWN_REASON
from app.study.flow import Step


def withdraw(session: Session, participant: Participant) -> None:
    """End an in-progress session at the participant's own request (answers so far are kept,
    and the export reports the path as ``withdrawn``); a finished session stays as it is."""
    if participant.status == "in_progress":
        now = utcnow()
        participant.status = "excluded"
        participant.excluded_at = now
        participant.exclusion_reason = WITHDRAWN_REASON
        participant.step = Step.excluded.value
        participant.step_entered_at = now
        participant.last_seen_at = now
    session.commit()
