"""The participant pages: a full scripted run, resuming, refusals and exclusion."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def test_full_run_reaches_completion_code(
    bot: Callable[[], Any], counts: Callable[[], dict[str, int]]
) -> None:
    b = bot()
    resp = b.start(PROLIFIC_PID="abc123", STUDY_ID="s1", SESSION_ID="x9")
    assert resp.status_code == 303
    assert resp.headers["location"] == "/s/demo/consent"
    b.advance_to("done")
    page = b.get("/s/demo/done")
    assert page.status_code == 200
    assert "TS-DEMO-2003" in page.text
    c = counts()
    assert c["participants"] == 1
    assert c["responses"] == 10
    assert c["screening_answers"] == 3
    assert c["playbacks"] == 4
