"""``transition-study run``: migrate, seed the demo study if absent, print the link, serve."""

from __future__ import annotations

import argparse
import logging
import secrets
import sys
from typing import Any

from app.settings import Settings, get_settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.migrate import upgrade_database
from app.study.motion_sources import StudySourceError
from app.study.seeding import seed_study
from app.study.study_file import StudyFileError, load_study
from stimuli.errors import StimuliError

logger = logging.getLogger(__name__)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "run",
        help="serve the participant study (migrates and seeds the demo study first)",
        description=(
            "Run `alembic upgrade head` on TS_DATABASE_URL, seed the study of TS_STUDY_FILE "
            "(default: the packaged paper protocol) with generated stimuli if it is absent, "
            "print the participant link and serve with uvicorn."
        ),
    )
    parser.add_argument(
        "--host", default="127.0.0.1", help="interface to bind (default %(default)s)"
    )
    parser.add_argument("--port", type=int, default=8000, help="port (default %(default)s)")
    parser.add_argument("--no-seed", action="store_true", help="do not create the study if absent")
    parser.set_defaults(handler=run)


def _accounts_hint(settings: Settings) -> str:
    """How to get into the dashboard: nothing when an account exists; in development a demo
    account with a random password printed once; otherwise the create-user command."""
    from sqlalchemy import func, select

    from app.experimenter.auth import create_experimenter
    from app.storage.models import Experimenter

    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            if session.scalar(select(func.count()).select_from(Experimenter)):
                return ""
            if settings.environment == "development":
                password = secrets.token_urlsafe(12)
                create_experimenter(session, "demo", password)
                return (
                    "Created the development account 'demo' with password "
                    f"{password!r} (shown once; development only)\n"
                )
    finally:
        engine.dispose()
    return "No experimenter account yet: create one with  transition-study create-user NAME\n"


def run(args: argparse.Namespace) -> int:
    settings = get_settings()
    try:
        config = load_study(settings.study_file)
    except StudyFileError as exc:
        sys.stderr.write(f"transition-study run: {exc}\n")
        return 2
    upgrade_database(settings)
    if not args.no_seed:
        engine = make_engine(settings)
        try:
            with make_sessionmaker(engine)() as session:
                _, created = seed_study(session, settings, config, source_path=settings.study_file)
        except (ImportError, AttributeError, NotImplementedError) as exc:
            sys.stderr.write(
                "transition-study run: the motion library cannot build the demo clips yet "
                f"({exc}); seed later or run with --no-seed\n"
            )
            return 2
        except (StudySourceError, StimuliError) as exc:
            sys.stderr.write(f"transition-study run: cannot make the study's clips: {exc}\n")
            return 2
        finally:
            engine.dispose()
        if created:
            logger.info("seeded study %r with generated clips", config.id)
    base = f"http://{args.host}:{args.port}"
    sys.stdout.write(
        f"\nParticipant link:  {base}/s/{config.id}/start?participant=YOUR-LABEL\n"
        f"Prolific link:     {base}/s/{config.id}/start?PROLIFIC_PID={{{{%PROLIFIC_PID%}}}}"
        "&STUDY_ID={{%STUDY_ID%}}&SESSION_ID={{%SESSION_ID%}}\n"
        f"Anonymous link:    {base}/s/{config.id}/start\n"
        f"Experimenter dashboard: {base}/dashboard\n"
        f"{_accounts_hint(settings)}"
        f"Export from the command line: transition-study export out/ --study {config.id}\n\n"
    )
    sys.stdout.flush()
    import uvicorn

    uvicorn.run("app.main:create_app", factory=True, host=args.host, port=args.port)
    return 0
