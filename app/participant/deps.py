"""FastAPI dependencies: settings, the database, a DB session (experimenter pages), and the
participant's token. Participant routes open their own short transactions
(:class:`~app.storage.db.Database`, run by :func:`database_work` on the event loop) and load
the participant inside them with :func:`load_participant`, so a transaction never awaits.

Browsers hold one token cookie per study (:func:`app.security.token_cookie`); scripted clients
send the token in a header. Every study page carries the participant id it was made for
(hidden form field ``participant_id``, header ``X-Participant-Id`` from study.js), so a tab
left over from a session that another study link replaced in this browser is told so (409
``stale-tab``) instead of answering for the new session."""

from __future__ import annotations

import functools
from collections.abc import Awaitable, Callable, Iterator
from typing import Annotated, ParamSpec, TypeVar

from fastapi import Depends, Request
from sqlalchemy import bindparam, select
from sqlalchemy.orm import Session

from app.errors import ConflictError, ForbiddenError, NotFoundError
from app.participant.participation import is_abandoned, session_expired
from app.security import (
    TOKEN_COOKIE,
    ParticipantToken,
    keyed_hash,
    read_token,
    same_hash,
    token_cookie,
)
from app.settings import Settings
from app.storage.db import Database
from app.storage.models import Participant, Study, table_of, utcnow
from app.study.catalog import study_definition

P = ParamSpec("P")
R = TypeVar("R")
TOKEN_HEADER = "x-participant-token"
PARTICIPANT_HEADER = "x-participant-id"


async def get_app_settings(request: Request) -> Settings:
    """The settings the app was created with (async: FastAPI runs a sync dependency in the
    thread pool, a hand-off for nothing)."""
    settings: Settings = request.app.state.settings
    return settings


def get_session(request: Request) -> Iterator[Session]:
    """One session per request; routes commit before they acknowledge."""
    with request.app.state.sessionmaker() as session:
        yield session


SettingsDep = Annotated[Settings, Depends(get_app_settings)]
SessionDep = Annotated[Session, Depends(get_session)]


def raw_token(request: Request, study_id: str | None = None) -> str | None:
    """The participant token from the header (scripted clients) or the study's cookie
    (browsers); without ``study_id``, any participant cookie (is there a participant here?)."""
    header = request.headers.get(TOKEN_HEADER)
    if header or study_id is not None:
        return header or request.cookies.get(token_cookie(study_id or ""))
    return next(iter(_cookie_tokens(request)), None)


def _cookie_tokens(request: Request) -> list[str]:
    prefix = TOKEN_COOKIE + "_"
    return [v for k, v in request.cookies.items() if k.startswith(prefix)]


async def get_database(request: Request) -> Database:
    """The app's :class:`~app.storage.db.Database` (no I/O: safe on the event loop)."""
    database: Database = request.app.state.database
    return database


DatabaseDep = Annotated[Database, Depends(get_database)]


def database_work(endpoint: Callable[P, R]) -> Callable[P, Awaitable[R]]:
    """Make a route of a sync function that takes ``db: DatabaseDep``: FastAPI resolves its
    parameters as before and the function runs through :meth:`Database.run` (on the event
    loop, without a thread hand-off)."""

    @functools.wraps(endpoint)
    async def route(*args: P.args, **kwargs: P.kwargs) -> R:
        db: Database = kwargs["db"]  # type: ignore[assignment]
        return await db.run(functools.partial(endpoint, *args, **kwargs))

    return route


def stale_tab(claimed: str) -> ConflictError:
    """The error for a page made for ``claimed`` when this browser now holds another session."""
    return ConflictError(
        f"this page belongs to an earlier session ({claimed}): another study link was opened "
        "in this browser since, and this browser now continues that one. Nothing was saved "
        "from this page; please close this tab and go on in the newest one",
        slug="stale-tab",
    )


def _no_session() -> ForbiddenError:
    return ForbiddenError(
        "there is no participant session in this browser; please open the study link "
        "you were given",
        slug="no-session",
    )


def _read(settings: Settings, raw: str) -> ParticipantToken:
    token = read_token(settings, raw)
    if token is None:
        raise ForbiddenError(
            "the participant token is not valid (altered, or made by another server)",
            slug="invalid-token",
        )
    return token


async def participant_token(study_id: str, request: Request) -> ParticipantToken:
    """The verified token of study ``study_id`` (the path's) for a study page: the header, or
    the study's cookie (no database work, no thread)."""
    settings: Settings = request.app.state.settings
    raw = raw_token(request, study_id)
    if raw is None:
        raise _no_session()
    return _read(settings, raw)


async def api_token(request: Request) -> ParticipantToken:
    """The verified token of an API request: the header token, or the study cookie holding
    the session that ``X-Participant-Id`` names (the only cookie when none is named)."""
    settings: Settings = request.app.state.settings
    claimed = request.headers.get(PARTICIPANT_HEADER) or None
    header = request.headers.get(TOKEN_HEADER)
    raws = [header] if header else _cookie_tokens(request)
    if not raws:
        raise _no_session()
    tokens = [_read(settings, raw) for raw in raws]
    if claimed is None:
        if len(tokens) > 1:
            raise ConflictError(
                "this browser holds sessions of several studies; please reload the page",
                slug="several-sessions",
            )
        return tokens[0]
    for token in tokens:
        if token.participant_id == claimed:
            return token
    raise stale_tab(claimed)


TokenDep = Annotated[ParticipantToken, Depends(participant_token)]
ApiTokenDep = Annotated[ParticipantToken, Depends(api_token)]


_studies = table_of(Study)
# the participant and its study's digest in one statement, built once (the study's definition
# then comes from the cache of parsed definitions without a query of its own)
_PARTICIPANT = (
    select(Participant, _studies.c.config_sha256)
    .join(_studies, _studies.c.id == Participant.study_id)
    .where(Participant.id == bindparam("participant_id"))
)
_LOCKED = _PARTICIPANT.with_for_update(of=Participant)  # PostgreSQL: FOR UPDATE OF participants


def load_participant(
    session: Session, settings: Settings, token: ParticipantToken, *, lock: bool
) -> Participant:
    """The participant behind ``token``; with ``lock`` its row is locked (PostgreSQL) for
    the rest of the caller's write transaction."""
    found = session.execute(
        _LOCKED if lock else _PARTICIPANT, {"participant_id": token.participant_id}
    ).one_or_none()
    if found is None:
        raise NotFoundError(
            f"participant {token.participant_id!r} is unknown", slug="unknown-participant"
        )
    participant: Participant = found[0]
    digest: str = found[1]
    if not same_hash(participant.browser_nonce_hash, keyed_hash(settings, "nonce", token.nonce)):
        raise ForbiddenError(
            "this session was continued in another browser (the study link was opened "
            "there), so this browser can no longer answer for it; please go on in the "
            "other browser, or open your study link again here to continue here",
            slug="session-moved",
        )
    config = study_definition(session, participant.study_id, digest)
    if is_abandoned(participant, config, utcnow()):
        raise session_expired(config)
    return participant


def check_page_participant(participant: Participant, claimed: str | None) -> None:
    """Refuse a form made for another participant than the one this browser now holds."""
    if claimed and claimed != participant.id:
        raise stale_tab(claimed)
