"""Against a real uvicorn process: balanced assignment under 200 simultaneous arrivals, and
no acknowledged answer lost when the server is SIGKILLed in the middle of a stream."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from sigkill_stream import check_sigkill_mid_stream
from sqlalchemy import select

from app.settings import Settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.models import Assignment

pytestmark = pytest.mark.slow


def test_200_simultaneous_arrivals_stay_balanced(
    seeded: Settings, live_server: Callable[[Settings], Any], arrivals: Any, sizes: Any
) -> None:
    server = live_server(seeded)
    statuses = arrivals(server.url, 200, "arrival")
    assert statuses == [303] * 200
    groups = sizes(seeded)
    assert sum(groups.values()) == 200
    assert abs(groups.get(1, 0) - groups.get(2, 0)) <= 1
    engine = make_engine(seeded)
    with make_sessionmaker(engine)() as session:
        reasons = list(session.scalars(select(Assignment.reason)))
    engine.dispose()
    assert len(reasons) == 200
    assert all(r.startswith(("group 1 smaller", "group 2 smaller", "tie")) for r in reasons)


def test_sigkill_mid_stream_loses_no_acknowledged_answer(
    seeded: Settings,
    live_server: Callable[[Settings], Any],
    app_client: Callable[[Settings], Any],
    make_bot: Callable[[Any], Any],
) -> None:
    check_sigkill_mid_stream(seeded, live_server, app_client, make_bot)
