"""What an experimenter does to one participant beyond exclusion and withdrawal: undo an
exclusion, and reset a session so the recruiter id starts again (both audit-logged)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from app.errors import ConflictError
from app.experimenter.dashboard_data import audit, study_participant
from app.security import keyed_hash, new_nonce
from app.settings import Settings
from app.storage.models import (
    AuditEntry,
    IdempotencyRecord,
    Participant,
    Playback,
    PlayStart,
    Response,
    ScreeningAnswer,
    utcnow,
)
from app.study.exits import EXPERIMENTER_REASON
from app.study.flow import Step


def undo_exclusion(
    session: Session, study_id: str, participant_id: str, *, actor: str
) -> Participant:
    """Take back an experimenter's exclusion: the status and step before it return."""
    p = study_participant(session, study_id, participant_id)
    if p.status != "excluded" or not (p.exclusion_reason or "").startswith(EXPERIMENTER_REASON):
        raise ConflictError(
            f"participant {p.id!r} is not excluded by the experimenter; nothing to undo",
            slug="not-excluded",
        )
    entry = session.scalars(
        select(AuditEntry)
        .where(AuditEntry.action == "exclude", AuditEntry.subject == p.id)
        .order_by(AuditEntry.id.desc())
        .limit(1)
    ).one_or_none()
    detail = entry.detail if entry is not None else {}
    status = str(detail.get("previous_status", "in_progress"))
    step = str(detail.get("previous_step", Step.done.value if p.completed_at else p.step))
    p.status = "completed" if status == "completed" else "in_progress"
    p.step = Step.done.value if p.status == "completed" else step
    reason = p.exclusion_reason
    p.excluded_at = None
    p.exclusion_reason = None
    if p.status == "in_progress":
        p.last_seen_at = utcnow()
    audit(
        session,
        actor,
        "undo_exclude",
        study_id=study_id,
        subject=p.id,
        detail={"restored_status": p.status, "restored_step": p.step, "reason": reason},
    )
    session.commit()
    return p


def reset_session(
    session: Session, settings: Settings, study_id: str, participant_id: str, *, actor: str
) -> dict[str, Any]:
    """Start the session over from the consent page, in the same group: its screening answers,
    answers, playbacks and play starts are deleted (counts logged), every browser's token stops
    working, and the recruiter id's link resumes it in any browser."""
    p = study_participant(session, study_id, participant_id)
    tables = (
        ("responses", Response),
        ("playbacks", Playback),
        ("play_starts", PlayStart),
        ("screening_answers", ScreeningAnswer),
        ("idempotency_records", IdempotencyRecord),
    )
    deleted = {
        name: int(
            session.scalar(
                select(func.count()).select_from(model).where(model.participant_id == p.id)
            )
            or 0
        )
        for name, model in tables
    }
    for _, model in tables:
        session.execute(delete(model).where(model.participant_id == p.id))
    detail: dict[str, Any] = {"status": p.status, "step": p.step, "deleted": deleted}
    now = utcnow()
    p.status = "in_progress"
    p.step = Step.consent.value
    p.instruction_page = 0
    p.step_entered_at = now
    p.last_seen_at = now
    p.completed_at = None
    p.excluded_at = None
    p.exclusion_reason = None
    p.browser_nonce_hash = keyed_hash(settings, "nonce", new_nonce())  # no browser holds it
    audit(session, actor, "reset", study_id=study_id, subject=p.id, detail=detail)
    session.commit()
    return detail
