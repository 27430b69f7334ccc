"""`transition-study export` on PostgreSQL before any migration, and with the server gone:
one line each, exit 1, nothing created."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import inspect
from sqlalchemy.engine import make_url

from app.cli import main
from app.settings import Settings, get_settings
from app.storage.db import make_engine

pytestmark = pytest.mark.pg


def _export(url: str, out: Path, monkeypatch: pytest.MonkeyPatch) -> int:
    monkeypatch.setenv("TS_DATABASE_URL", url)
    get_settings.cache_clear()
    try:
        return main(["export", str(out)])
    finally:
        get_settings.cache_clear()


def test_export_on_an_empty_postgres_database(
    pg_settings: Settings,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert _export(pg_settings.database_url, tmp_path / "out", monkeypatch) == 1
    err = capsys.readouterr().err
    shown = make_url(pg_settings.database_url).render_as_string(hide_password=True)
    assert err == (
        f"transition-study export: error: no study tables in the database at {shown}; "
        "run `make run` first (or set TS_DATABASE_URL)\n"
    )
    assert not (tmp_path / "out").exists()
    engine = make_engine(pg_settings)
    try:
        with engine.connect() as connection:
            assert inspect(connection).get_table_names() == []  # nothing was created
    finally:
        engine.dispose()


def test_export_with_the_server_gone_is_one_line(
    pg_settings: Settings,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    url = make_url(pg_settings.database_url).set(port=1)  # nothing listens on port 1
    assert _export(url.render_as_string(hide_password=False), tmp_path / "o", monkeypatch) == 1
    err = capsys.readouterr().err
    assert err.startswith("transition-study export: error: cannot open the study database at ")
    assert err.count("\n") == 1
    assert "Traceback" not in err
