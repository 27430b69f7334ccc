"""FastAPI dependencies: settings, a DB session, and the participant behind the token."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.errors import ForbiddenError, NotFoundError
from app.participant.participation import is_abandoned, session_expired
from app.security import TOKEN_COOKIE, keyed_hash, read_token, same_hash
from app.settings import Settings
from app.storage.models import Participant, utcnow
from app.study.catalog import get_study

TOKEN_HEADER = "x-participant-token"


def get_app_settings(request: Request) -> Settings:
    """The settings the app was created with."""
    settings: Settings = request.app.state.settings
    return settings


def get_session(request: Request) -> Iterator[Session]:
    """One session per request; routes commit before they acknowledge."""
    with request.app.state.sessionmaker() as session:
        yield session


SettingsDep = Annotated[Settings, Depends(get_app_settings)]
SessionDep = Annotated[Session, Depends(get_session)]


def raw_token(request: Request) -> str | None:
    """The participant token from the cookie (browsers) or the header (scripted clients)."""
    return request.cookies.get(TOKEN_COOKIE) or request.headers.get(TOKEN_HEADER)


def current_participant(
    request: Request, session: SessionDep, settings: SettingsDep
) -> Participant:
    """The participant whose signed token came with the request (row locked for the request)."""
    raw = raw_token(request)
    if raw is None:
        raise ForbiddenError(
            "there is no participant session in this browser; please open the study link "
            "you were given",
            slug="no-session",
        )
    token = read_token(settings, raw)
    if token is None:
        raise ForbiddenError(
            "the participant token is not valid (altered, or made by another server)",
            slug="invalid-token",
        )
    participant = session.scalars(
        select(Participant).where(Participant.id == token.participant_id).with_for_update()
    ).one_or_none()
    if participant is None:
        raise NotFoundError(
            f"participant {token.participant_id!r} is unknown", slug="unknown-participant"
        )
    if not same_hash(participant.browser_nonce_hash, keyed_hash(settings, "nonce", token.nonce)):
        raise ForbiddenError(
            "this token belongs to another browser session of the participant",
            slug="token-mismatch",
        )
    _, config = get_study(session, participant.study_id)
    if is_abandoned(participant, config, utcnow()):
        raise session_expired(config)
    return participant


CurrentParticipant = Annotated[Participant, Depends(current_participant)]
