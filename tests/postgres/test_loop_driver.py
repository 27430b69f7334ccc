"""PostgreSQL: the participants' requests run on the event loop through asyncpg
(:meth:`app.storage.db.Database.run`), so one waiting for a row lock leaves the server
answering everyone else, and connections the server closed cost one retried 503, no 500."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import httpx
import psycopg
import pytest

from app.settings import Settings

pytestmark = pytest.mark.pg

RATINGS = {"quality": 1, "natural": 2, "realistic": 3, "noticeable": 0}


def _plain(settings: Settings) -> str:
    return settings.database_url.replace("postgresql+psycopg://", "postgresql://")


def test_a_lock_wait_leaves_the_server_answering_others(
    pg_settings: Settings,
    prepare_db: Callable[[Settings], Any],
    live_server: Callable[..., Any],
    make_bot: Callable[[Any], Any],
    count_rows: Callable[[Settings], dict[str, int]],
) -> None:
    """One server process; a participant's row locked elsewhere for 2 s: their answer waits
    for the lock (and is then stored once), while another participant's pages are served
    at once (with statements blocking the loop, they would wait the 2 s too)."""
    prepare_db(pg_settings)
    settings = pg_settings.model_copy(update={"db_lock_timeout_ms": 10_000})
    server = live_server(settings)
    with (
        httpx.Client(base_url=server.url, timeout=30) as a,
        httpx.Client(base_url=server.url, timeout=30) as b,
    ):
        waiting, other = make_bot(a), make_bot(b)
        waiting.enrol(participant="pg-wait")
        waiting.advance_to("questionnaire_1")
        other.enrol(participant="pg-other")
        other.advance_to("instructions")
        before = count_rows(settings)
        answered: list[httpx.Response] = []
        with psycopg.connect(_plain(settings)) as holder:
            holder.execute(
                "SELECT id FROM participants WHERE participant_label = 'pg-wait' FOR UPDATE"
            )
            answering = threading.Thread(
                target=lambda: answered.append(
                    waiting.answer("questionnaire_1", RATINGS, key="pg-wait-0001")
                )
            )
            answering.start()
            time.sleep(0.5)  # the answer is waiting for the row lock now
            served = []
            t0 = time.monotonic()
            for _ in range(5):
                served.append(other.get(f"/s/{other.study_id}/instructions").status_code)
            elapsed = time.monotonic() - t0
            still_waiting = answering.is_alive()
            time.sleep(max(0.0, 2.0 - elapsed))
            holder.rollback()
        answering.join(timeout=30)
    assert served == [200] * 5
    assert elapsed < 1.0, f"5 pages of another participant took {elapsed:.2f} s"
    assert still_waiting, "the answer should have been waiting for the lock"
    assert [r.status_code for r in answered] == [201]
    assert count_rows(settings)["responses"] == before["responses"] + len(RATINGS)


def test_connections_the_server_closed_cost_one_503_then_serve(
    pg_settings: Settings,
    prepare_db: Callable[[Settings], Any],
    app_client: Callable[[Settings], Any],
    make_bot: Callable[[Any], Any],
    count_rows: Callable[[Settings], dict[str, int]],
) -> None:
    """Every connection of the app ended by the server (as by a restart): the next
    requests answer 503 with Retry-After or succeed, never 500, and the pool recovers; an
    answer retried with its key is stored once."""
    prepare_db(pg_settings)
    with app_client(pg_settings) as client:
        bot = make_bot(client)
        bot.enrol(participant="pg-restart")
        bot.advance_to("questionnaire_1")
        before = count_rows(pg_settings)
        with psycopg.connect(_plain(pg_settings), autocommit=True) as admin:
            ended = admin.execute(
                "SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity "
                "WHERE datname = current_database() AND pid <> pg_backend_pid()"
            ).fetchone()
        assert ended is not None
        assert ended[0] >= 1
        statuses = []
        for _ in range(3):
            response = bot.answer("questionnaire_1", RATINGS, key="pg-restart-0001")
            statuses.append(response.status_code)
            if response.status_code == 503:
                assert response.headers["retry-after"] == str(pg_settings.retry_after_s)
                continue
            break
        assert statuses[-1] == 201, statuses
        assert set(statuses) <= {503, 201}, statuses
        pages = [bot.get(f"/s/{bot.study_id}/{bot.current_step()}").status_code for _ in range(2)]
        assert pages == [200, 200]
    assert count_rows(pg_settings)["responses"] == before["responses"] + len(RATINGS)
