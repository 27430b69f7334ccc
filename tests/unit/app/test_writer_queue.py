"""The SQLite writer queue: one holder at a time, turns in arrival order, bounded waits."""

from __future__ import annotations

import threading
import time

from app.storage.db import WriterQueue


def test_turns_are_granted_in_arrival_order() -> None:
    queue = WriterQueue()
    assert queue.acquire(1.0)
    order: list[int] = []
    threads = []
    for k in range(5):
        t = threading.Thread(target=lambda k=k: (queue.acquire(10.0), order.append(k)))
        t.start()
        threads.append(t)
        time.sleep(0.05)  # so the arrival order is k
    assert order == []  # nobody gets in while the turn is held
    for _ in range(5):
        queue.release()
        time.sleep(0.05)
    for t in threads:
        t.join(5)
    assert order == [0, 1, 2, 3, 4]
    queue.release()
    assert queue.acquire(0.01)


def test_a_wait_gives_up_after_its_timeout_and_leaves_the_line() -> None:
    queue = WriterQueue()
    assert queue.acquire(1.0)
    started = time.monotonic()
    assert not queue.acquire(0.1)
    assert 0.09 <= time.monotonic() - started < 2.0
    queue.release()  # nobody waiting any more: the mutex is free
    assert queue.acquire(0.01)
