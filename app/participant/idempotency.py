"""Keyed requests: the first result is stored with the data it wrote, in the same commit, and
returned again for every retry with the same key."""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from sqlalchemy import bindparam, insert, select
from sqlalchemy.orm import Session

from app.errors import ConflictError, InvalidResponseError
from app.storage.models import IdempotencyRecord, table_of, utcnow

KEY_RE = re.compile(r"^[A-Za-z0-9_.:-]{8,128}$")
_records = table_of(IdempotencyRecord)
_EARLIER = select(_records.c.request_sha256, _records.c.status_code, _records.c.body).where(
    _records.c.participant_id == bindparam("participant_id"),
    _records.c.endpoint == bindparam("endpoint"),
    _records.c.key == bindparam("key"),
)
_REMEMBER = insert(_records)


@dataclass(frozen=True, slots=True)
class Earlier:
    """The stored result of a keyed request."""

    status_code: int
    body: dict[str, Any]


def checked_key(key: str | None, *, field: str = "Idempotency-Key") -> str | None:
    """``key`` if it is a well-formed idempotency key (or None); InvalidResponseError if not."""
    if key is not None and not KEY_RE.match(key):
        raise InvalidResponseError(
            "the idempotency key must be 8-128 characters of letters, digits or _.:-",
            errors=[{"field": field, "message": "malformed", "given": key[:200]}],
        )
    return key


def request_digest(payload: Mapping[str, Any]) -> str:
    """A digest of the meaningful request content (key and timing fields excluded)."""
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def replay(
    session: Session, participant_id: str, endpoint: str, key: str, digest: str
) -> Earlier | None:
    """The stored result of an earlier request with ``key``, if any."""
    record = (
        session.connection()
        .execute(_EARLIER, {"participant_id": participant_id, "endpoint": endpoint, "key": key})
        .one_or_none()
    )
    if record is None:
        return None
    if record.request_sha256 != digest:
        raise ConflictError(
            f"idempotency key {key!r} was already used for a different request",
            slug="idempotency-key-reused",
        )
    return Earlier(int(record.status_code), record.body)


def remember(
    session: Session,
    participant_id: str,
    endpoint: str,
    key: str,
    digest: str,
    status_code: int,
    body: dict[str, Any],
) -> None:
    """Store the result of the first request with ``key`` (committed with its data)."""
    session.connection().execute(
        _REMEMBER,
        {
            "participant_id": participant_id,
            "endpoint": endpoint,
            "key": key,
            "request_sha256": digest,
            "status_code": status_code,
            "body": body,
            "created_at": utcnow(),
        },
    )
