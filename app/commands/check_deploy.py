"""``transition-study check-deploy``: list every setting that is unsafe for a public server
(like Django's ``check --deploy``); exit status 1 when there is any, 0 when there is none."""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.settings import Settings

MIN_HSTS_S = 180 * 24 * 3600
MAX_SAFE_BODY_BYTES = 10 * 1024 * 1024


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "check-deploy",
        help="list the settings that are unsafe for a public (production) server",
        description=(
            "Read the TS_* settings like the server does and list every unsafe one: "
            "TS_ENVIRONMENT, TS_SECRET_KEY, TS_COOKIE_SECURE, TS_HSTS_SECONDS, "
            "TS_TRUSTED_PROXIES, TS_MAX_BODY_BYTES and uvicorn's FORWARDED_ALLOW_IPS. "
            "Exit status 1 when any is found, 0 when none."
        ),
    )
    parser.set_defaults(handler=check_deploy)


def deploy_problems(settings: Settings, environ: dict[str, str] | None = None) -> list[str]:
    """One line per unsafe setting (empty when the deployment is safe)."""
    from app.settings import DEV_SECRET

    environ = dict(os.environ) if environ is None else environ
    problems: list[str] = []
    if not settings.production:
        problems.append(
            f"TS_ENVIRONMENT is {settings.environment!r}: set it to 'production' (Secure "
            "cookies, HSTS, the API schema only for experimenters, secret checks)"
        )
    secret = settings.secret_key.get_secret_value()
    if secret in (DEV_SECRET, "") or len(secret) < 32:
        problems.append(
            "TS_SECRET_KEY is the development default or shorter than 32 characters: set a "
            "long random secret (python -c 'import secrets; print(secrets.token_urlsafe(48))')"
        )
    if not settings.secure_cookies:
        problems.append(
            "TS_COOKIE_SECURE is off: session and participant cookies would travel over plain "
            "HTTP; leave it unset in production or set it to true"
        )
    if settings.hsts_max_age_s < MIN_HSTS_S:
        problems.append(
            f"TS_HSTS_SECONDS is {settings.hsts_max_age_s}: browsers are not told to insist on "
            f"HTTPS; use at least {MIN_HSTS_S} (180 days) or leave it unset in production"
        )
    for net in settings.trusted_proxy_networks:
        if net.num_addresses > 2**16 or (net.is_global and net.num_addresses > 256):
            problems.append(
                f"TS_TRUSTED_PROXIES holds {net}: anyone in that range can forge "
                "X-Forwarded-For and escape the login throttle; name only your proxies"
            )
    if settings.max_body_bytes > MAX_SAFE_BODY_BYTES:
        problems.append(
            f"TS_MAX_BODY_BYTES is {settings.max_body_bytes}: more than "
            f"{MAX_SAFE_BODY_BYTES} bytes lets one request tie up memory; the default is 65536"
        )
    forwarded = environ.get("FORWARDED_ALLOW_IPS", "").strip()
    if forwarded:
        problems.append(
            f"FORWARDED_ALLOW_IPS is {forwarded!r}: uvicorn would rewrite client addresses "
            "from X-Forwarded-For itself; unset it and name proxies in TS_TRUSTED_PROXIES"
        )
    return problems


def check_deploy(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from app.settings import Settings

    del args
    try:
        settings = Settings()
    except ValidationError as exc:
        sys.stdout.write("transition-study check-deploy: the settings do not validate:\n")
        for err in exc.errors():
            sys.stdout.write(f"  - {err['msg']}\n")
        return 1
    problems = deploy_problems(settings)
    if not problems:
        sys.stdout.write("transition-study check-deploy: no unsafe settings found\n")
        return 0
    sys.stdout.write(f"transition-study check-deploy: {len(problems)} unsafe setting(s):\n")
    sys.stdout.writelines(f"  - {p}\n" for p in problems)
    return 1
