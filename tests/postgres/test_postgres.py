"""The same guarantees on PostgreSQL: migrations, the participant flow, bad input, balance
under 200 simultaneous arrivals and a SIGKILL mid-stream."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import psycopg
import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from scripted_participants import check_concurrent_participants
from sigkill_stream import check_sigkill_mid_stream
from sqlalchemy import inspect

from app.settings import Settings
from app.storage.db import Base, make_engine
from app.storage.migrate import downgrade_database, upgrade_database

pytestmark = pytest.mark.pg


def test_migrations_match_models_and_downgrade(pg_settings: Settings) -> None:
    upgrade_database(pg_settings)
    engine = make_engine(pg_settings)
    try:
        with engine.connect() as conn:
            diffs = compare_metadata(
                MigrationContext.configure(conn, opts={"compare_type": True}), Base.metadata
            )
            assert "responses" in inspect(conn).get_table_names()
        assert diffs == []
        downgrade_database(pg_settings)
        with engine.connect() as conn:
            assert set(inspect(conn).get_table_names()) <= {"alembic_version"}
    finally:
        engine.dispose()


def test_full_run_and_bad_input(
    pg_settings: Settings,
    prepare_db: Callable[[Settings], Any],
    app_client: Callable[[Settings], Any],
    make_bot: Callable[[Any], Any],
    count_rows: Callable[[Settings], dict[str, int]],
) -> None:
    prepare_db(pg_settings)
    with app_client(pg_settings) as client:
        b = make_bot(client)
        b.start(PROLIFIC_PID="pg-1")
        b.advance_to("questionnaire_1")
        before = count_rows(pg_settings)
        bad = b.answer("questionnaire_1", {"quality": 7}, key="pg-bad-0001")
        assert bad.status_code == 422
        assert count_rows(pg_settings) == before
        first = b.answer(
            "questionnaire_1",
            {"quality": 1, "natural": 2, "realistic": 3, "noticeable": 0},
            key="pg-key-0001",
        )
        again = b.answer(
            "questionnaire_1",
            {"quality": 1, "natural": 2, "realistic": 3, "noticeable": 0},
            key="pg-key-0001",
        )
        assert first.status_code == again.status_code == 201
        assert first.json() == again.json()
        b.advance_to("done")
        assert "TS-DEMO-2003" in b.get("/s/demo/done").text
        returner = make_bot(client)  # another browser: the completion page again
        assert returner.start(PROLIFIC_PID="pg-1").headers["location"] == "/s/demo/done"
        assert "TS-DEMO-2003" in returner.get("/s/demo/done").text
    counts = count_rows(pg_settings)
    assert counts["responses"] == 10
    assert counts["participants"] == 1


@pytest.mark.slow
def test_200_simultaneous_arrivals_stay_balanced(
    pg_settings: Settings,
    prepare_db: Callable[[Settings], Any],
    live_server: Callable[[Settings], Any],
    arrivals: Any,
    sizes: Any,
) -> None:
    prepare_db(pg_settings)
    server = live_server(pg_settings)
    statuses = arrivals(server.url, 200, "pg-arrival")
    assert statuses == [303] * 200
    groups = sizes(pg_settings)
    assert sum(groups.values()) == 200
    assert abs(groups.get(1, 0) - groups.get(2, 0)) <= 1


@pytest.mark.slow
def test_sigkill_mid_stream_loses_no_acknowledged_answer(
    pg_settings: Settings,
    prepare_db: Callable[[Settings], Any],
    live_server: Callable[[Settings], Any],
    app_client: Callable[[Settings], Any],
    make_bot: Callable[[Any], Any],
) -> None:
    prepare_db(pg_settings)
    check_sigkill_mid_stream(pg_settings, live_server, app_client, make_bot)


@pytest.mark.slow
def test_100_concurrent_participants_on_two_workers(
    pg_settings: Settings,
    prepare_db: Callable[[Settings], Any],
    live_server: Callable[..., Any],
) -> None:
    """``transition-study run --workers 2``: the balance lock lives in the database, so two
    processes still fill the groups exactly; all finish, nothing lost or duplicated."""
    prepare_db(pg_settings)
    server = live_server(pg_settings, workers=2)
    check_concurrent_participants(pg_settings, server.url)


def test_lock_timeout_is_503_with_retry_after(
    pg_settings: Settings,
    prepare_db: Callable[[Settings], Any],
    app_client: Callable[[Settings], Any],
    make_bot: Callable[[Any], Any],
    count_rows: Callable[[Settings], dict[str, int]],
) -> None:
    """A participant row locked elsewhere past lock_timeout: 503 + Retry-After, nothing stored;
    the retry with the same key stores the answers once."""
    prepare_db(pg_settings)
    busy = pg_settings.model_copy(update={"db_lock_timeout_ms": 200})
    ratings = {"quality": 1, "natural": 2, "realistic": 3, "noticeable": 0}
    with app_client(busy) as client:
        bot = make_bot(client)
        bot.start(participant="pg-busy")
        bot.advance_to("questionnaire_1")
        before = count_rows(busy)
        plain = busy.database_url.replace("postgresql+psycopg://", "postgresql://")
        with psycopg.connect(plain) as other:
            other.execute("SELECT id FROM participants FOR UPDATE")
            locked = bot.answer("questionnaire_1", ratings, key="pg-busy-0001")
            other.rollback()
        assert locked.status_code == 503
        assert locked.headers["retry-after"] == str(busy.retry_after_s)
        assert locked.json()["type"] == "/problems/busy"
        assert count_rows(busy) == before
        again = bot.answer("questionnaire_1", ratings, key="pg-busy-0001")
        assert again.status_code == 201
        assert count_rows(busy)["responses"] == before["responses"] + 4
