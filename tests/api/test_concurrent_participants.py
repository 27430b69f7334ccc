"""Against a real uvicorn process on SQLite: 100 scripted participants at once walk the whole
flow (tests/scripted_participants.py); all finish without a 5xx, the groups stay balanced and
the database holds exactly the acknowledged answers and playbacks. A correctness test, not a
timed one (the latency figures come from benchmarks/load_study.py)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from scripted_participants import check_concurrent_participants

from app.settings import Settings

pytestmark = pytest.mark.slow


def test_100_concurrent_participants_finish_balanced_and_stored(
    seeded: Settings, live_server: Callable[[Settings], Any]
) -> None:
    server = live_server(seeded)
    check_concurrent_participants(seeded, server.url)
