"""Signed participant tokens (itsdangerous) and salted hashes of recruiter ids."""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass

from itsdangerous import BadSignature, URLSafeSerializer

from app.settings import Settings

TOKEN_COOKIE = "ts_participant"
_TOKEN_SALT = "participant-token-v1"


@dataclass(frozen=True, slots=True)
class ParticipantToken:
    participant_id: str
    nonce: str


def _serializer(settings: Settings) -> URLSafeSerializer:
    return URLSafeSerializer(settings.secret_key.get_secret_value(), salt=_TOKEN_SALT)


def new_nonce() -> str:
    """A fresh random browser nonce (kept only in the cookie; the DB stores its hash)."""
    return secrets.token_urlsafe(24)


def new_participant_id() -> str:
    """A pseudonymous participant id made by the server."""
    return "p_" + secrets.token_hex(8)


def make_token(settings: Settings, participant_id: str, nonce: str) -> str:
    """The signed cookie value binding a browser to a participant."""
    return _serializer(settings).dumps({"p": participant_id, "n": nonce})


def read_token(settings: Settings, token: str) -> ParticipantToken | None:
    """The token's content, or ``None`` when it is forged or malformed."""
    try:
        data = _serializer(settings).loads(token)
    except BadSignature:
        return None
    if not isinstance(data, dict):
        return None
    pid, nonce = data.get("p"), data.get("n")
    if not isinstance(pid, str) or not isinstance(nonce, str):
        return None
    return ParticipantToken(pid, nonce)


def keyed_hash(settings: Settings, purpose: str, value: str) -> str:
    """HMAC-SHA256 of ``value`` keyed with the secret (hex); used for recruiter ids and nonces."""
    key = settings.secret_key.get_secret_value().encode()
    return hmac.new(key, f"{purpose}\x00{value}".encode(), hashlib.sha256).hexdigest()


def same_hash(a: str, b: str) -> bool:
    """Constant-time comparison of two hex digests."""
    return hmac.compare_digest(a, b)
