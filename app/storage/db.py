"""Engine, sessions and the write discipline of the study database.

SQLite (the default) gets WAL, foreign keys and a busy timeout. Its sessions start their
transactions with ``BEGIN IMMEDIATE`` (the write lock up front, so a transaction that reads
and then writes never fails on the lock upgrade), except read-only sessions
(:meth:`Database.reading`), which take no lock at all under WAL. PostgreSQL is selected by the
URL alone; its connections get ``lock_timeout`` and ``statement_timeout``.

The request handlers use :class:`Database`: :meth:`~Database.reading` for reads and
:meth:`~Database.writing` for one short write transaction, each opened and finished within
one call that awaits nothing (participant requests: :meth:`Database.run`, on the event loop;
experimenter pages: a thread-pool call), so no transaction ever waits on the event loop or for
a thread while it holds a lock. On SQLite the writers of a process queue in arrival order
before ``BEGIN IMMEDIATE`` (:class:`WriterQueue`: waiting threads sleep instead of polling the
file lock), so the busy timeout only covers other processes (the CLI). Lock waits past the
timeouts raise, and the app answers 503 with ``Retry-After`` (:mod:`app.errors`)."""

from __future__ import annotations

import sqlite3
import threading
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any, TypeVar

from anyio import to_thread
from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import DeclarativeBase, Session, sessionmaker

from app.errors import ServiceBusyError
from app.settings import Settings

T = TypeVar("T")
# set while :meth:`Database.run` runs a request's work on the event loop (SQLite)
_ON_LOOP: ContextVar[bool] = ContextVar("ts_db_on_loop", default=False)
_COMMITTED_ON_LOOP: ContextVar[bool] = ContextVar("ts_db_committed_on_loop", default=False)
READ_ONLY = "ts_read_only"  # execution option: a SQLite transaction without the write lock
POOL_MARGIN = 4  # connections beyond the thread pool (lifespan, event-loop work)


class LockTakenOnLoop(Exception):
    """A write on the event loop found SQLite's write lock taken (by another process, or by a
    session of this one that needs the loop to finish): :meth:`Database.run` runs the request
    again in a thread, where waiting for the lock blocks nobody."""


class Base(DeclarativeBase):
    """Declarative base of every ORM model (its metadata is what Alembic compares)."""


def pool_size(settings: Settings) -> int:
    """Connections per process: one per thread-pool thread plus a margin, so a thread never
    waits for a connection."""
    return settings.thread_pool_size + POOL_MARGIN


def make_engine(settings: Settings) -> Engine:
    """A new engine for ``settings.database_url`` (dispose it when done)."""
    url = make_url(settings.database_url)
    pool: dict[str, Any] = {
        "pool_size": pool_size(settings),
        "max_overflow": 0,
        "pool_timeout": settings.db_pool_timeout_s,
    }
    if url.get_backend_name() != "sqlite":
        options = (
            f"-c lock_timeout={settings.db_lock_timeout_ms} "
            f"-c statement_timeout={settings.db_statement_timeout_ms} "
            f"-c idle_in_transaction_session_timeout={settings.db_statement_timeout_ms * 4}"
        )
        return create_engine(url, pool_pre_ping=True, connect_args={"options": options}, **pool)
    if url.database and url.database != ":memory:":
        Path(url.database).parent.mkdir(parents=True, exist_ok=True)
    busy_ms = settings.db_lock_timeout_ms
    engine = create_engine(
        url, connect_args={"check_same_thread": False, "timeout": busy_ms / 1000}, **pool
    )

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Take transaction control away from pysqlite so BEGIN below is ours.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute(f"PRAGMA busy_timeout={int(busy_ms)}")
        cursor.execute("PRAGMA synchronous=FULL")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Any) -> None:
        read_only = connection.get_execution_options().get(READ_ONLY, False)
        if read_only or not _ON_LOOP.get():
            connection.exec_driver_sql("BEGIN" if read_only else "BEGIN IMMEDIATE")
            return
        # on the event loop: never wait for the lock (its holder may need the loop to let go)
        raw = connection.connection.driver_connection
        raw.execute("PRAGMA busy_timeout=0")
        try:
            raw.execute("BEGIN IMMEDIATE")
        except sqlite3.OperationalError as exc:
            raise LockTakenOnLoop() from exc
        finally:
            raw.execute(f"PRAGMA busy_timeout={int(busy_ms)}")

    return engine


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    """Sessions that keep loaded objects usable after commit (we render after committing)."""
    return sessionmaker(bind=engine, expire_on_commit=False)


class WriterQueue:
    """A first-come-first-served mutex: SQLite writers of one process take turns in arrival
    order (a plain lock lets a thread lose the race again and again under load)."""

    def __init__(self) -> None:
        self._guard = threading.Lock()
        self._held = False
        self._waiting: deque[threading.Event] = deque()

    @property
    def waiting(self) -> int:
        """How many threads are waiting for their turn."""
        with self._guard:
            return len(self._waiting)

    def acquire(self, timeout_s: float) -> bool:
        """Wait at most ``timeout_s`` for the turn; whether it was granted."""
        with self._guard:
            if not self._held:
                self._held = True
                return True
            turn = threading.Event()
            self._waiting.append(turn)
        if turn.wait(timeout_s):
            return True
        with self._guard:
            if turn.is_set():  # granted just as the wait ended
                return True
            self._waiting.remove(turn)
            return False

    def release(self) -> None:
        """Hand the turn to the longest waiter, or free the mutex."""
        with self._guard:
            if self._waiting:
                self._waiting.popleft().set()  # ownership passes directly
            else:
                self._held = False


class Database:
    """One engine per process with its sessions: short read and write transactions."""

    def __init__(self, settings: Settings) -> None:
        self.engine = make_engine(settings)
        self.sessionmaker = make_sessionmaker(self.engine)
        self.is_sqlite = self.engine.dialect.name == "sqlite"
        self._writer = WriterQueue()
        # a turn in the queue is bounded like a statement: waiting in line holds no lock
        self._writer_wait_s = settings.db_statement_timeout_ms / 1000

    @contextmanager
    def reading(self) -> Iterator[Session]:
        """A read-only session (no lock on SQLite); closed, never committed, on exit."""
        with self.sessionmaker() as session:
            session.connection(execution_options={READ_ONLY: True})
            yield session

    @contextmanager
    def writing(self) -> Iterator[Session]:
        """One write transaction, committed on exit and rolled back on an error.

        SQLite: the process's writers queue in arrival order (at most the statement timeout)
        and then ``BEGIN IMMEDIATE`` (other processes: at most the lock timeout).
        PostgreSQL: a plain transaction; rows are locked as the code asks
        (``SELECT ... FOR UPDATE``), each wait bounded by ``lock_timeout``.
        """
        on_loop = self.is_sqlite and _ON_LOOP.get()
        if self.is_sqlite and not self._writer.acquire(0 if on_loop else self._writer_wait_s):
            if on_loop:  # a thread of this process is writing: wait for it in a thread
                raise LockTakenOnLoop()
            raise ServiceBusyError("the database is busy; please try again in a moment")
        try:
            with self.sessionmaker() as session:
                yield session
                session.commit()
            if on_loop:
                _COMMITTED_ON_LOOP.set(True)
        finally:
            if self.is_sqlite:
                self._writer.release()

    async def run(self, work: Callable[[], T]) -> T:
        """Run ``work`` (its own short transactions, nothing awaited inside) for a request:
        right here on the event loop.

        A participant request's statements take microseconds (SQLite) or a loopback round
        trip (PostgreSQL), and handing each request to a thread, the threads then contending
        for the interpreter lock, cost more than the work: measured with ``make load``, 2.4
        instead of 4 ms of CPU a request on SQLite, and on PostgreSQL with two workers 3.7
        instead of 4.6 ms (max latency 4.4 instead of 10.4 s). The transactions of one process
        thus run one at a time.

        SQLite: a write never waits for the lock on the loop: when another process, or a
        session of this process (an experimenter page's, which needs the loop to send its
        response before it closes), holds it, :class:`LockTakenOnLoop` sends the whole request
        to a thread, where it waits as long as the lock timeout allows. (Only when none of its
        writes had committed yet; otherwise 503 and the page retries with the same key.)
        PostgreSQL: a row lock held by another process is waited for here, at most the lock
        timeout, then 503; experimenter sessions hold no row locks once they committed."""
        if not self.is_sqlite:
            return work()
        on_loop = _ON_LOOP.set(True)
        committed = _COMMITTED_ON_LOOP.set(False)
        try:
            return work()
        except LockTakenOnLoop:
            if _COMMITTED_ON_LOOP.get():
                raise ServiceBusyError(
                    "the database is busy; please try again in a moment"
                ) from None
        finally:
            _ON_LOOP.reset(on_loop)
            _COMMITTED_ON_LOOP.reset(committed)
        return await to_thread.run_sync(work)  # the copied context says: not on the loop

    def dispose(self) -> None:
        self.engine.dispose()
