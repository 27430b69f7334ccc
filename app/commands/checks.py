"""Checks a command makes before its work: input files exist, output folders exist, the study
database is there. Each failure is a :class:`CommandError` that ``app.cli`` prints as one line.

This module stays light (no SQLAlchemy, numpy or FastAPI at import time) so that
``transition-study --help`` does not pay for them.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from app.settings import Settings

EXIT_DATA = 1
"""Exit status for bad data, missing files or a missing database (``app.cli`` documents it)."""
EXIT_USAGE = 2
"""Exit status for a wrong invocation (argparse's usage errors use it too)."""


class CommandError(Exception):
    """A user error a command reports in one line, with an exit status (1 unless usage)."""

    def __init__(self, message: str, *, status: int = EXIT_DATA) -> None:
        super().__init__(message)
        self.exit_status = status


def require_file(path: Path, what: str) -> Path:
    """``path`` if it is a readable file; else a :class:`CommandError` naming ``what``."""
    if not path.exists():
        raise CommandError(f"{what} {str(path)!r} does not exist")
    if not path.is_file():
        raise CommandError(f"{what} {str(path)!r} is not a file")
    return path


def require_dir(path: Path, what: str) -> Path:
    """``path`` if it is a folder; else a :class:`CommandError` naming ``what``."""
    if not path.exists():
        raise CommandError(f"{what} {str(path)!r} does not exist")
    if not path.is_dir():
        raise CommandError(f"{what} {str(path)!r} is not a folder")
    return path


def writable_file(path: Path, what: str) -> Path:
    """``path`` if a file can be written there: its folder exists and ``path`` is no folder."""
    parent = path.parent
    if path.is_dir():
        raise CommandError(f"{what} {str(path)!r} is a folder, not a file name")
    if not parent.is_dir():
        raise CommandError(
            f"cannot write {what} {str(path)!r}: the folder {str(parent)!r} does not exist"
        )
    return path


def writable_dir(path: Path, what: str) -> Path:
    """``path`` if it is a folder or can be made one (its nearest existing ancestor is a folder)."""
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise CommandError(f"cannot write {what} {str(path)!r}: {str(probe)!r} is not a folder")
    return path


def database_hint() -> str:
    """The way out printed with every missing-database message."""
    return "run `make run` first (or set TS_DATABASE_URL)"


def require_study_database(settings: Settings) -> None:
    """Refuse, without creating anything, a database that has no study tables yet.

    For SQLite the file must exist and hold the ``studies`` table; for another server the
    table must exist (a server that cannot be reached is reported in one line as well).
    """
    from sqlalchemy import create_engine, inspect
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import SQLAlchemyError

    url = make_url(settings.database_url)
    if url.get_backend_name() == "sqlite":
        database = url.database or ""
        if database in ("", ":memory:"):
            raise CommandError(f"no study database at {database or ':memory:'}; {database_hint()}")
        path = Path(database).resolve()
        if not path.is_file():
            raise CommandError(f"no study database at {path}; {database_hint()}")
        where = str(path)
    else:
        where = url.render_as_string(hide_password=True)
    engine = create_engine(url)
    try:
        with engine.connect() as connection:
            has_studies = inspect(connection).has_table("studies")
    except SQLAlchemyError as exc:
        orig = getattr(exc, "orig", None)
        first = str(orig if orig is not None else exc).splitlines()
        raise CommandError(
            f"cannot open the study database at {where}: {first[0] if first else exc}"
        ) from exc
    finally:
        engine.dispose()
    if not has_studies:
        raise CommandError(f"no study tables in the database at {where}; {database_hint()}")
