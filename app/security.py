"""Signed participant tokens (itsdangerous) and salted hashes of recruiter ids."""

from __future__ import annotations

import functools
import hashlib
import hmac
import secrets
from dataclasses import dataclass

from itsdangerous import BadSignature, URLSafeSerializer
from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.settings import Settings

TOKEN_COOKIE = "ts_participant"  # the prefix: one cookie per study, see token_cookie()
_TOKEN_SALT = "participant-token-v1"


@dataclass(frozen=True, slots=True)
class ParticipantToken:
    participant_id: str
    nonce: str


def token_cookie(study_id: str) -> str:
    """The cookie holding this browser's participant token for one study (study ids are
    slugs, valid in cookie names): sessions of two studies never share a cookie."""
    return f"{TOKEN_COOKIE}_{study_id}"


@functools.lru_cache(maxsize=8)
def _serializer_for(secret: str) -> URLSafeSerializer:
    return URLSafeSerializer(secret, salt=_TOKEN_SALT)


def _serializer(settings: Settings) -> URLSafeSerializer:
    # one per secret: making one derives its signing key, every request would pay for that
    return _serializer_for(settings.secret_key.get_secret_value())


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


# -- security headers: one middleware gives every response (pages, JSON API, errors, static
# files) the browser security headers; the 500 page's handler adds them with add_missing().
CSP = (
    "default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'; "
    "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)
"""Scripts, styles and images only from this site (the pages have no inline code)."""

BASE_HEADERS: tuple[tuple[str, str], ...] = (
    ("Content-Security-Policy", CSP),
    ("X-Frame-Options", "DENY"),
    ("X-Content-Type-Options", "nosniff"),
    ("Referrer-Policy", "same-origin"),
    ("Cross-Origin-Opener-Policy", "same-origin"),
    ("Permissions-Policy", "camera=(), microphone=(), geolocation=(), payment=()"),
)


def header_list(hsts_seconds: int) -> list[tuple[str, str]]:
    """:data:`BASE_HEADERS`, plus HSTS (``max-age`` seconds) when ``hsts_seconds > 0``."""
    headers = list(BASE_HEADERS)
    if hsts_seconds > 0:
        headers.append(("Strict-Transport-Security", f"max-age={hsts_seconds}; includeSubDomains"))
    return headers


def add_missing(headers: MutableHeaders, hsts_seconds: int) -> None:
    """Set each security header that ``headers`` does not have yet."""
    for name, value in header_list(hsts_seconds):
        if name not in headers:
            headers[name] = value


class SecurityHeaders:
    """Add :data:`BASE_HEADERS` (and HSTS with ``hsts_seconds > 0``) to every HTTP response."""

    def __init__(self, app: ASGIApp, *, hsts_seconds: int = 0) -> None:
        self.app = app
        self.hsts_seconds = hsts_seconds
        # encoded once: the ASGI headers of every response are a list of lowercase bytes pairs
        self._raw = [
            (name.lower().encode("latin-1"), value.encode("latin-1"))
            for name, value in header_list(hsts_seconds)
        ]

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", ()))
                present = {name.lower() for name, _ in headers}
                headers += [pair for pair in self._raw if pair[0] not in present]
                message["headers"] = headers
            await send(message)

        await self.app(scope, receive, send_with_headers)
