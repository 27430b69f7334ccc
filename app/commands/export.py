"""``transition-study export``: the tidy tables of SPEC §6 and the codebook."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from sqlalchemy import select

from app.errors import NotFoundError
from app.settings import get_settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.models import Study
from app.study.export import write_export


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "export",
        help="write responses, participants and the codebook (CSV or JSON)",
        description=(
            "Write responses.{csv,json}, participants.{csv,json}, codebook.json and "
            "codebook.md for one study of TS_DATABASE_URL into OUT_DIR."
        ),
    )
    parser.add_argument("--format", choices=("csv", "json"), default="csv", dest="fmt")
    parser.add_argument("out_dir", type=Path, metavar="OUT_DIR")
    parser.add_argument("--study", default=None, help="study id (default: the only study)")
    parser.add_argument(
        "--include-pilot", action="store_true", help="include pilot sessions (left out by default)"
    )
    parser.add_argument(
        "--include-excluded",
        action="store_true",
        help="keep the answers of excluded participants in responses (left out by default; "
        "participants always lists them with their status)",
    )
    parser.set_defaults(handler=export)


def export(args: argparse.Namespace) -> int:
    settings = get_settings()
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            study_id = args.study
            if study_id is None:
                ids = list(session.scalars(select(Study.id).order_by(Study.id)))
                if len(ids) != 1:
                    sys.stderr.write(
                        f"transition-study export: the database holds studies {ids}; "
                        "choose one with --study\n"
                    )
                    return 2
                study_id = ids[0]
            try:
                paths = write_export(
                    session,
                    study_id,
                    args.out_dir,
                    args.fmt,
                    include_pilot=args.include_pilot,
                    include_excluded=args.include_excluded,
                )
            except NotFoundError as exc:
                sys.stderr.write(f"transition-study export: {exc.detail}\n")
                return 2
    finally:
        engine.dispose()
    for path in paths:
        sys.stdout.write(f"{path}\n")
    return 0
