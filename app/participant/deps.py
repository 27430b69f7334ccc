"""FastAPI dependencies: settings, the database, a DB session (experimenter pages), and the
participant's token. Participant routes open their own short transactions
(:class:`~app.storage.db.Database`) and load the participant inside them with
:func:`load_participant`, so a transaction never spans two thread-pool calls."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.errors import ForbiddenError, NotFoundError
from app.participant.participation import is_abandoned, session_expired
from app.security import TOKEN_COOKIE, ParticipantToken, keyed_hash, read_token, same_hash
from app.settings import Settings
from app.storage.db import Database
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


def get_database(request: Request) -> Database:
    """The app's :class:`~app.storage.db.Database` (no I/O: safe on the event loop)."""
    database: Database = request.app.state.database
    return database


DatabaseDep = Annotated[Database, Depends(get_database)]


async def participant_token(request: Request) -> ParticipantToken:
    """The verified participant token of the request (no database work, no thread)."""
    settings: Settings = request.app.state.settings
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
    return token


TokenDep = Annotated[ParticipantToken, Depends(participant_token)]


def load_participant(
    session: Session, settings: Settings, token: ParticipantToken, *, lock: bool
) -> Participant:
    """The participant behind ``token``; with ``lock`` its row is locked (PostgreSQL) for
    the rest of the caller's write transaction."""
    query = select(Participant).where(Participant.id == token.participant_id)
    participant = session.scalars(query.with_for_update() if lock else query).one_or_none()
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
