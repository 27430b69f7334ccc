"""A lock wait past the timeout is a 503 with Retry-After (problem+json for the API, a page
that reloads itself for the study pages), never a 500, and stores nothing."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from app.settings import Settings


@contextmanager
def write_lock_held(settings: Settings) -> Iterator[None]:
    """Another process's writer: holds SQLite's write lock until the block ends."""
    path = settings.database_url.removeprefix("sqlite:///")
    conn = sqlite3.connect(path, isolation_level=None)
    try:
        conn.execute("BEGIN IMMEDIATE")
        yield
        conn.execute("ROLLBACK")
    finally:
        conn.close()


def test_lock_timeout_is_503_with_retry_after_and_changes_nothing(
    seeded: Settings,
    app_client: Callable[[Settings], Any],
    make_bot: Callable[[Any], Any],
    count_rows: Callable[[Settings], dict[str, int]],
) -> None:
    busy = seeded.model_copy(update={"db_lock_timeout_ms": 200, "retry_after_s": 2})
    with app_client(busy) as client:
        bot = make_bot(client)
        bot.start(participant="busy-1")
        bot.advance_to("questionnaire_1")
        before = count_rows(busy)
        ratings = {"quality": 1, "natural": 2, "realistic": 3, "noticeable": 0}
        with write_lock_held(busy):
            api = bot.answer("questionnaire_1", ratings, key="busy-key-0001")
            page = bot.post_form("questionnaire_1", {**{k: str(v) for k, v in ratings.items()}})
            newcomer = make_bot(client)
            consent_page = newcomer.start(participant="busy-2")  # a read: no write lock needed
            arrival = newcomer.post_form("consent", {"agree": "yes"})  # the enrolment writes
        assert api.status_code == 503
        assert api.headers["retry-after"] == "2"
        assert api.headers["content-type"].startswith("application/problem+json")
        assert api.json()["type"] == "/problems/busy"
        assert consent_page.status_code == 200
        assert page.status_code == arrival.status_code == 503
        assert arrival.headers["retry-after"] == "2"
        assert '<meta http-equiv="refresh" content="2">' in arrival.text
        assert "BUSY" in arrival.text
        assert count_rows(busy) == before
        # the retry with the same key, once the lock is free, stores the answers once
        again = bot.answer("questionnaire_1", ratings, key="busy-key-0001")
        assert again.status_code == 201
        after = count_rows(busy)
        assert after["responses"] == before["responses"] + 4
        assert after["participants"] == before["participants"]


def test_reads_need_no_write_lock(
    seeded: Settings, app_client: Callable[[Settings], Any], make_bot: Callable[[Any], Any]
) -> None:
    """Page views and clip JSON are answered while another process holds the write lock."""
    busy = seeded.model_copy(update={"db_lock_timeout_ms": 200})
    with app_client(busy) as client:
        bot = make_bot(client)
        bot.start(participant="reader-1")
        bot.advance_to("example_walk")
        clip = bot.clip_id("example_walk")
        with write_lock_held(busy):
            assert bot.get("/s/demo/example_walk").status_code == 200
            assert bot.get(f"/api/clips/{clip}").status_code == 200
