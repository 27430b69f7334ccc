"""Keyed requests: the first result is stored with the data it wrote, in the same commit, and
returned again for every retry with the same key."""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.errors import ConflictError, InvalidResponseError
from app.storage.models import IdempotencyRecord

KEY_RE = re.compile(r"^[A-Za-z0-9_.:-]{8,128}$")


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
) -> IdempotencyRecord | None:
    """The stored result of an earlier request with ``key``, if any."""
    record = session.scalars(
        select(IdempotencyRecord).where(
            IdempotencyRecord.participant_id == participant_id,
            IdempotencyRecord.endpoint == endpoint,
            IdempotencyRecord.key == key,
        )
    ).one_or_none()
    if record is not None and record.request_sha256 != digest:
        raise ConflictError(
            f"idempotency key {key!r} was already used for a different request",
            slug="idempotency-key-reused",
        )
    return record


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
    session.add(
        IdempotencyRecord(
            participant_id=participant_id,
            endpoint=endpoint,
            key=key,
            request_sha256=digest,
            status_code=status_code,
            body=body,
        )
    )
