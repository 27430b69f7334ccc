"""Participant requests run on the event loop (Database.run), but a SQLite write never waits
there for the write lock: a lock held elsewhere (another process, or an experimenter page's
session, which needs the loop to close) sends the request to a thread, and the loop goes on."""

from __future__ import annotations

import asyncio
import sqlite3
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from sqlalchemy import make_url, text

from app.errors import ServiceBusyError
from app.settings import Settings
from app.storage.db import Database


def _holder(settings: Settings) -> sqlite3.Connection:
    """Another connection holding SQLite's write lock (BEGIN IMMEDIATE)."""
    path = make_url(settings.database_url).database
    assert path is not None
    holder = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
    holder.execute("BEGIN IMMEDIATE")
    return holder


def _rename(db: Database, title: str) -> Callable[[], str]:
    def work() -> str:
        with db.writing() as session:
            session.connection().execute(
                text("UPDATE studies SET title = :t WHERE id = 'demo'"), {"t": title}
            )
        return threading.current_thread().name

    return work


def _title(db: Database) -> str:
    with db.reading() as session:
        return str(session.connection().execute(text("SELECT title FROM studies")).scalar())


@pytest.fixture
def db(settings: Settings, prepare_db: Callable[[Settings], object]) -> Database:
    prepare_db(settings)
    return Database(settings.model_copy(update={"db_lock_timeout_ms": 5000}))


def test_an_uncontended_write_runs_on_the_loop(db: Database) -> None:
    async def main() -> tuple[str, str]:
        return await db.run(_rename(db, "on the loop")), threading.current_thread().name

    ran_in, loop_thread = asyncio.run(main())
    assert ran_in == loop_thread
    assert _title(db) == "on the loop"


def test_a_write_that_finds_the_lock_taken_waits_in_a_thread_not_on_the_loop(
    db: Database, settings: Settings
) -> None:
    holder = _holder(settings)
    threading.Timer(1.0, holder.execute, args=("ROLLBACK",)).start()

    async def main() -> tuple[float, str, str]:
        write = asyncio.create_task(db.run(_rename(db, "after the lock")))
        started = time.perf_counter()
        await asyncio.sleep(0.05)  # the loop must get here long before the lock is let go
        lag = time.perf_counter() - started
        return lag, await write, threading.current_thread().name

    lag, ran_in, loop_thread = asyncio.run(main())
    holder.close()
    assert lag < 0.5, f"the event loop was blocked for {lag:.2f} s"
    assert ran_in != loop_thread
    assert _title(db) == "after the lock"


def test_a_request_whose_earlier_write_committed_is_not_run_twice(
    db: Database, settings: Settings, tmp_path: Path
) -> None:
    writes: list[str] = []

    def work() -> None:
        with db.writing() as session:
            session.connection().execute(text("UPDATE studies SET title = 'first'"))
        writes.append("first")
        holder = _holder(settings)  # now the second write finds the lock taken
        try:
            with db.writing() as session:
                session.connection().execute(text("UPDATE studies SET title = 'second'"))
        finally:
            holder.execute("ROLLBACK")
            holder.close()

    with pytest.raises(ServiceBusyError):
        asyncio.run(db.run(work))
    assert writes == ["first"]  # not repeated in a thread
    assert _title(db) == "first"
