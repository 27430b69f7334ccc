"""``transition-study create-user NAME``: an experimenter account (argon2 hash)."""

from __future__ import annotations

import argparse
import getpass
import sys
from typing import Any

from app.errors import AppError
from app.experimenter.auth import MIN_PASSWORD_LENGTH, create_experimenter
from app.settings import get_settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.migrate import upgrade_database


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "create-user",
        help="create an experimenter account for the dashboard",
        description=(
            "Create an experimenter account in TS_DATABASE_URL (migrated first). The password "
            f"(at least {MIN_PASSWORD_LENGTH} characters) is asked twice on the terminal, or "
            "read from the first line of standard input with --password-stdin."
        ),
    )
    parser.add_argument("name", metavar="NAME", help="user name (letters, digits, _.@-)")
    parser.add_argument(
        "--password-stdin", action="store_true", help="read the password from standard input"
    )
    parser.set_defaults(handler=create_user)


def _password(from_stdin: bool) -> str | None:
    if from_stdin:
        return sys.stdin.readline().rstrip("\r\n")
    first = getpass.getpass("Password: ")
    if getpass.getpass("Repeat the password: ") != first:
        sys.stderr.write("transition-study create-user: the passwords differ\n")
        return None
    return first


def create_user(args: argparse.Namespace) -> int:
    settings = get_settings()
    password = _password(args.password_stdin)
    if password is None:
        return 2
    upgrade_database(settings)
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            user = create_experimenter(session, args.name, password)
    except AppError as exc:
        sys.stderr.write(f"transition-study create-user: error: {exc.detail}\n")
        return 2
    finally:
        engine.dispose()
    sys.stdout.write(f"created experimenter {user.username!r}; log in at /dashboard/login\n")
    return 0
