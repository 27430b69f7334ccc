"""Schema changes through Alembic only (the app never calls ``create_all``)."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config

from app.settings import Settings

MIGRATIONS_DIR = Path(__file__).resolve().parents[2] / "migrations"


def alembic_config(settings: Settings) -> Config:
    """An Alembic config for ``settings`` (the URL is read by ``migrations/env.py``)."""
    ini = MIGRATIONS_DIR.parent / "alembic.ini"
    cfg = Config(str(ini)) if ini.exists() else Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.attributes["settings"] = settings
    cfg.attributes["configure_logger"] = False
    return cfg


def upgrade_database(settings: Settings, revision: str = "head") -> None:
    """Bring the database to ``revision`` (default: the newest)."""
    command.upgrade(alembic_config(settings), revision)


def downgrade_database(settings: Settings, revision: str = "base") -> None:
    """Take the database back to ``revision`` (default: empty)."""
    command.downgrade(alembic_config(settings), revision)
