"""A stream of answers to a live server that is SIGKILLed mid-stream, then restarted: the
check that no acknowledged answer is lost, shared by the SQLite and the PostgreSQL suites."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import httpx
from sqlalchemy import select

from app.settings import Settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.models import Response

RATINGS = {"quality": 3, "natural": 2, "realistic": 4, "noticeable": 1}


def check_sigkill_mid_stream(
    settings: Settings,
    live_server: Callable[[Settings], Any],
    app_client: Callable[[Settings], Any],
    make_bot: Callable[[Any], Any],
) -> None:
    """18 participants answer questionnaire 1 from 3 threads; the server is killed after a third
    are acknowledged; every acknowledged answer must be stored, and after a restart the
    retries (same keys) return the originals and store the rest, with no duplicates."""
    n = 18
    with app_client(settings) as client:
        bots = []
        for k in range(n):
            b = make_bot(client)
            b.start(participant=f"kill-{k}")
            b.advance_to("questionnaire_1")
            bots.append((b.token, f"kill-key-{k:04d}"))
    server = live_server(settings)
    acked: dict[str, dict[str, Any]] = {}
    lock = threading.Lock()
    queue = list(bots)

    def writer() -> None:
        with httpx.Client(base_url=server.url, timeout=5) as http:
            while True:
                with lock:
                    if not queue:
                        return
                    token, key = queue.pop(0)
                body = {
                    "step": "questionnaire_1",
                    "answers": [{"item_id": i, "rating_raw": v} for i, v in RATINGS.items()],
                }
                try:
                    resp = http.post(
                        "/api/responses",
                        json=body,
                        headers={"x-participant-token": token, "Idempotency-Key": key},
                    )
                except httpx.TransportError:
                    return
                if resp.status_code == 201:
                    with lock:
                        acked[key] = resp.json()
                time.sleep(0.01)

    threads = [threading.Thread(target=writer) for _ in range(3)]
    for t in threads:
        t.start()
    deadline = time.monotonic() + 20
    while len(acked) < n // 3 and time.monotonic() < deadline:
        time.sleep(0.005)
    server.kill()
    for t in threads:
        t.join()
    assert n // 3 <= len(acked) < n, "the kill should land mid-stream"

    engine = make_engine(settings)
    with make_sessionmaker(engine)() as session:
        stored = {
            key: sorted((r.item_id, r.rating_raw) for r in rows)
            for key in acked
            if (
                rows := list(
                    session.scalars(select(Response).where(Response.idempotency_key == key))
                )
            )
        }
    engine.dispose()
    assert set(stored) == set(acked)
    assert all(v == sorted(RATINGS.items()) for v in stored.values())

    # after a restart every client retries with its key: originals replayed, the rest stored
    restarted = live_server(settings)
    with httpx.Client(base_url=restarted.url, timeout=10) as http:
        for token, key in bots:
            body = {
                "step": "questionnaire_1",
                "answers": [{"item_id": i, "rating_raw": v} for i, v in RATINGS.items()],
            }
            resp = http.post(
                "/api/responses",
                json=body,
                headers={"x-participant-token": token, "Idempotency-Key": key},
            )
            assert resp.status_code == 201, resp.text
            if key in acked:
                assert resp.json() == acked[key]
    engine = make_engine(settings)
    with make_sessionmaker(engine)() as session:
        total = len(list(session.scalars(select(Response.id))))
    engine.dispose()
    assert total == 4 * n
