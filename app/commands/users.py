"""``transition-study create-user NAME [--reset]``: an experimenter account (argon2 hash)."""

from __future__ import annotations

import argparse
import getpass
import sys
from typing import Any

from app.commands.checks import EXIT_USAGE, CommandError

MIN_PASSWORD_LENGTH = 10  # app.experimenter.auth.MIN_PASSWORD_LENGTH (checked by a test)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "create-user",
        help="create an experimenter account for the dashboard, or reset its password",
        description=(
            "Create an experimenter account in TS_DATABASE_URL (migrated first), or with "
            "--reset give an existing account a new password (its login sessions end; this is "
            "how to recover the development account 'demo' that `make run` created). The "
            f"password (at least {MIN_PASSWORD_LENGTH} characters) is asked twice on the "
            "terminal, or read from the first line of standard input with --password-stdin."
        ),
    )
    parser.add_argument("name", metavar="NAME", help="user name (letters, digits, _.@-)")
    parser.add_argument(
        "--password-stdin", action="store_true", help="read the password from standard input"
    )
    parser.add_argument(
        "--reset",
        action="store_true",
        help="set a new password for the existing account NAME instead of creating one",
    )
    parser.set_defaults(handler=create_user)


def _password(from_stdin: bool) -> str:
    if from_stdin:
        return sys.stdin.readline().rstrip("\r\n")
    first = getpass.getpass("Password: ")
    if getpass.getpass("Repeat the password: ") != first:
        raise CommandError("the passwords differ", status=EXIT_USAGE)
    return first


def create_user(args: argparse.Namespace) -> int:
    from app.errors import AppError
    from app.experimenter.auth import create_experimenter, set_password
    from app.experimenter.dashboard_data import audit
    from app.settings import get_settings
    from app.storage.db import make_engine, make_sessionmaker
    from app.storage.migrate import upgrade_database

    settings = get_settings()
    password = _password(args.password_stdin)
    upgrade_database(settings)
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            if args.reset:
                user = set_password(session, args.name, password)
                audit(session, "create-user --reset", "reset_password", subject=user.username)
                session.commit()
            else:
                user = create_experimenter(session, args.name, password)
    except AppError as exc:
        hint = " (give it a new password with --reset)" if exc.slug == "user-exists" else ""
        raise CommandError(f"{exc.detail}{hint}") from exc
    finally:
        engine.dispose()
    done = "new password for" if args.reset else "created"
    sys.stdout.write(f"{done} experimenter {user.username!r}; log in at /dashboard/login\n")
    return 0
