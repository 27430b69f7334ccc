"""A participant's way through the flow: enrolment, the step pages and playback records.

Every function validates fully, writes in the caller's transaction and commits, so an answer
is acknowledged only once it is stored."""

from __future__ import annotations

import random
import re
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.errors import ConflictError, ForbiddenError, InvalidResponseError
from app.participant.assignment import assign, lock_study
from app.participant.target import refuse_when_full
from app.security import (
    ParticipantToken,
    keyed_hash,
    new_nonce,
    new_participant_id,
    same_hash,
)
from app.settings import Settings
from app.storage.models import Participant, ScreeningAnswer, utcnow
from app.study.flow import (
    At,
    Step,
    next_at,
    parse_at,
)
from app.study.study_file import StudyConfig

_LABEL_RE = re.compile(r"^[A-Za-z0-9_.@:-]{1,128}$")


@dataclass(frozen=True, slots=True)
class Recruitment:
    """Recruitment parameters from the study link (raw values; stored only hashed)."""

    source: str
    label: str | None = None
    recruiter_study: str | None = None
    recruiter_session: str | None = None


@dataclass(frozen=True, slots=True)
class Enrolment:
    participant: Participant
    nonce: str | None  # set when a new browser token must be issued
    resumed: bool


def recruitment_from_query(params: Mapping[str, str]) -> Recruitment:
    """Read ``PROLIFIC_PID``/``STUDY_ID``/``SESSION_ID`` or ``participant`` from the link."""
    errors = [
        {"field": name, "message": "must be 1-128 letters, digits or _.@:-", "given": value}
        for name in ("PROLIFIC_PID", "STUDY_ID", "SESSION_ID", "participant")
        if (value := params.get(name)) is not None and not _LABEL_RE.match(value)
    ]
    if errors:
        raise InvalidResponseError(
            "the study link has malformed recruitment parameters: "
            + ", ".join(e["field"] for e in errors),
            errors=errors,
            slug="invalid-link",
        )
    if pid := params.get("PROLIFIC_PID"):
        return Recruitment("prolific", pid, params.get("STUDY_ID"), params.get("SESSION_ID"))
    if label := params.get("participant"):
        return Recruitment("label", label)
    return Recruitment("anonymous")


def _hash(settings: Settings, study_id: str, kind: str, value: str | None) -> str | None:
    return None if value is None else keyed_hash(settings, f"{kind}:{study_id}", value)


def token_matches(settings: Settings, participant: Participant, token: ParticipantToken) -> bool:
    """Whether ``token`` is this participant's browser token."""
    return participant.id == token.participant_id and same_hash(
        participant.browser_nonce_hash, keyed_hash(settings, "nonce", token.nonce)
    )


def enrol(
    session: Session,
    settings: Settings,
    config: StudyConfig,
    recruitment: Recruitment,
    *,
    token: ParticipantToken | None,
    user_agent: str | None,
    rng: random.Random,
    now: datetime | None = None,
) -> Enrolment:
    """Resume this browser's session, refuse a used label, or enrol and assign a new one."""
    now = now or utcnow()
    study = lock_study(session, config.id)
    current = session.get(Participant, token.participant_id) if token is not None else None
    if current is not None and (
        token is None
        or current.study_id != config.id
        or not token_matches(settings, current, token)
    ):
        current = None
    label_hash = _hash(settings, config.id, "label", recruitment.label)
    if label_hash is not None:
        existing = session.scalars(
            select(Participant).where(
                Participant.study_id == config.id, Participant.recruiter_label_hash == label_hash
            )
        ).one_or_none()
        if existing is not None:
            if existing.status == "completed":
                raise ConflictError(
                    "this participant id has already completed the study; thank you",
                    slug="already-completed",
                )
            if existing.status == "excluded":
                raise ConflictError(
                    "this participant id has already taken part (the session was ended early)",
                    slug="already-excluded",
                )
            if is_abandoned(existing, config, now):
                raise session_expired(config)
            if current is not None and current.id == existing.id:
                current.last_seen_at = now
                session.commit()
                return Enrolment(current, None, True)
            raise ConflictError(
                "this participant id is already in progress in another browser; please "
                "continue there",
                slug="in-progress-elsewhere",
            )
    elif current is not None:
        if is_abandoned(current, config, now):
            raise session_expired(config)
        current.last_seen_at = now
        session.commit()
        return Enrolment(current, None, True)
    elif not config.recruitment.allow_anonymous:
        raise ForbiddenError(
            "this study needs a participant id in the link (PROLIFIC_PID or participant)",
            slug="missing-participant-id",
        )
    if not study.recruitment_open:
        raise ForbiddenError(
            "this study is not recruiting at the moment; thank you for your interest",
            slug="recruitment-closed",
        )
    timeout = timedelta(minutes=config.abandonment_timeout_minutes)
    if not study.pilot_mode:
        refuse_when_full(session, study, config, now=now, timeout=timeout)
    return _new_participant(
        session,
        settings,
        config,
        recruitment,
        pilot=study.pilot_mode,
        user_agent=user_agent,
        rng=rng,
        now=now,
    )


def enrol_preview(
    session: Session,
    settings: Settings,
    config: StudyConfig,
    *,
    user_agent: str | None,
    rng: random.Random,
) -> Enrolment:
    """A fresh pilot session for an experimenter's preview, whatever the study's state
    (a draft, closed recruitment, a reached target): the real flow, left out of the data."""
    now = utcnow()
    lock_study(session, config.id)
    return _new_participant(
        session,
        settings,
        config,
        Recruitment("preview"),
        pilot=True,
        user_agent=user_agent,
        rng=rng,
        now=now,
    )


def _new_participant(
    session: Session,
    settings: Settings,
    config: StudyConfig,
    recruitment: Recruitment,
    *,
    pilot: bool,
    user_agent: str | None,
    rng: random.Random,
    now: datetime,
) -> Enrolment:
    """Create and assign a participant (the caller holds the study lock); committed."""
    label_hash = _hash(settings, config.id, "label", recruitment.label)
    nonce = new_nonce()
    participant = Participant(
        id=new_participant_id(),
        study_id=config.id,
        status="in_progress",
        step=Step.consent.value,
        instruction_page=0,
        step_entered_at=now,
        recruiter_label_hash=label_hash,
        recruiter_source=recruitment.source,
        recruiter_study_hash=_hash(settings, config.id, "study", recruitment.recruiter_study),
        recruiter_session_hash=_hash(settings, config.id, "session", recruitment.recruiter_session),
        browser_nonce_hash=keyed_hash(settings, "nonce", nonce),
        user_agent=(user_agent or "")[:512] or None,
        started_at=now,
        last_seen_at=now,
        pilot=pilot,
    )
    timeout = timedelta(minutes=config.abandonment_timeout_minutes)
    orders: dict[int, str] = {g.number: g.order for g in config.design()}
    assign(session, participant, orders=orders, now=now, timeout=timeout, rng=rng)
    session.commit()
    return Enrolment(participant, nonce, False)


def require_study(participant: Participant, study_id: str) -> None:
    """Refuse a token of another study's participant."""
    if participant.study_id != study_id:
        raise ForbiddenError(
            f"this browser's participant session belongs to another study, not {study_id!r}",
            slug="other-study",
        )


def is_abandoned(participant: Participant, config: StudyConfig, now: datetime) -> bool:
    """Whether an in-progress session has been idle for longer than the abandonment timeout.

    The balance stops counting such a session
    (:func:`app.participant.assignment.group_counts`) and its
    group may be refilled, so it must not come back and count again: a returning participant
    is told the session expired. (The stored status stays ``in_progress``; the exports and
    the dashboard report it as ``abandoned``, derived the same way.)
    """
    timeout = timedelta(minutes=config.abandonment_timeout_minutes)
    return participant.status == "in_progress" and participant.last_seen_at < now - timeout


def session_expired(config: StudyConfig) -> ConflictError:
    """The error a participant whose session was abandoned gets."""
    minutes = f"{config.abandonment_timeout_minutes:g}"
    return ConflictError(
        f"this session expired after {minutes} minutes without activity, so it cannot be "
        "continued; thank you for your time",
        slug="session-expired",
    )


def current_at(participant: Participant) -> At:
    """Where ``participant`` is in the flow (step and pair block)."""
    at = parse_at(participant.step)
    if at is None:
        raise ValueError(f"participant {participant.id!r} has an unknown step {participant.step!r}")
    return at


def current_step(participant: Participant) -> Step:
    """The step ``participant`` is at (in whichever pair block)."""
    return current_at(participant).step


def _enter(participant: Participant, at: At, now: datetime) -> None:
    participant.step = at.key
    participant.step_entered_at = now
    participant.last_seen_at = now
    if at.step is Step.done and participant.status != "excluded":
        participant.status = "completed"
        participant.completed_at = now


def advance(participant: Participant, *, now: datetime, n_blocks: int = 1) -> At:
    """Move ``participant`` to the place after its current one (``n_blocks`` pairs)."""
    at = next_at(current_at(participant), n_blocks=n_blocks)
    _enter(participant, at, now)
    return at


def submit_consent(session: Session, participant: Participant, *, agreed: bool) -> None:
    if not agreed:
        raise InvalidResponseError(
            "please tick the consent box to take part, or close this page to leave",
            errors=[{"field": "agree", "message": "must be ticked", "given": None}],
        )
    advance(participant, now=utcnow())
    session.commit()


def submit_screening(
    session: Session, participant: Participant, config: StudyConfig, answers: Mapping[str, str]
) -> bool:
    """Store the screening answers; returns whether the participant was excluded."""
    errors: list[dict[str, Any]] = []
    for q in config.screening:
        value = answers.get(q.id)
        if value not in q.options:
            errors.append({"field": q.id, "message": f"choose one of {q.options}", "given": value})
    if errors:
        raise InvalidResponseError(
            "please answer every screening question", errors=errors, slug="invalid-screening"
        )
    now = utcnow()
    reasons = []
    for q in config.screening:
        excludes = answers[q.id] in q.exclude_if
        if excludes:
            reasons.append(f"{q.id}={answers[q.id]}")
        session.add(
            ScreeningAnswer(
                participant_id=participant.id,
                question_id=q.id,
                answer=answers[q.id],
                excludes=excludes,
                answered_at=now,
            )
        )
    if reasons:
        participant.status = "excluded"
        participant.excluded_at = now
        participant.exclusion_reason = "screening: " + ", ".join(reasons)
        _enter(participant, next_at(At(Step.screening), excluded=True), now)
    else:
        advance(participant, now=now)
    session.commit()
    return bool(reasons)


def submit_instructions(
    session: Session, participant: Participant, config: StudyConfig, *, page: int
) -> None:
    """Move to the next instruction page, or past the instructions after the last one."""
    if page != participant.instruction_page:
        return  # a stale form (back button, second tab): the current page stands
    now = utcnow()
    if page + 1 < len(config.instructions):
        participant.instruction_page = page + 1
        participant.last_seen_at = now
    else:
        advance(participant, now=now)
    session.commit()
