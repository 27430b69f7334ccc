"""The ways out of a session and what each gives the participant: the completion code, the
screened-out code, the withdrawn ("Stop taking part") code, and the export's exit columns."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from app.settings import Settings
from app.storage.db import make_engine, make_sessionmaker
from app.study.export import participant_columns, participant_rows
from app.study.study_file import load_study

SCREEN_OUT = {"adult": "yes", "colour_vision": "no", "animation_experience": "no"}


def _rows(settings: Settings) -> dict[str, dict[str, Any]]:
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            return {r["participant_id"]: r for r in participant_rows(session, "demo")}
    finally:
        engine.dispose()


def test_screened_out_participant_gets_the_screened_out_code(
    bot: Callable[[], Any], seeded: Settings
) -> None:
    b = bot()
    b.start(participant="screened")
    b.advance_to("screening")
    assert b.post_form("screening", SCREEN_OUT).headers["location"] == "/s/demo/excluded"
    page = b.get("/s/demo/excluded")
    assert page.status_code == 200
    assert "not a match" in page.text
    assert 'id="screened-out-code">TS-DEMO-SCREENED<' in page.text
    assert "TS-DEMO-2003" not in page.text  # never the completion code
    (row,) = _rows(seeded).values()
    assert (row["exit_path"], row["exit_code"]) == ("screened_out", "TS-DEMO-SCREENED")


def test_withdrawing_asks_first_then_ends_with_the_withdrawn_code(
    bot: Callable[[], Any], seeded: Settings
) -> None:
    b = bot()
    b.start(participant="leaver")
    b.advance_to("instructions")
    page = b.get("/s/demo/instructions")
    assert 'href="/s/demo/withdraw"' in page.text  # the link on every in-progress page
    confirm = b.get("/s/demo/withdraw")
    assert confirm.status_code == 200
    assert "Stop taking part?" in confirm.text
    # a POST without the confirmation changes nothing
    assert b.post_form("withdraw", {}).headers["location"] == "/s/demo/instructions"
    assert _rows(seeded)[next(iter(_rows(seeded)))]["status"] == "in_progress"
    assert b.post_form("withdraw", {"confirm": "yes"}).headers["location"] == "/s/demo/excluded"
    page = b.get("/s/demo/excluded")
    assert "You have stopped taking part" in page.text
    assert 'id="completion-code">TS-DEMO-RETURNED<' in page.text
    assert 'href="/s/demo/withdraw"' not in page.text
    assert b.get("/s/demo/screening").headers["location"] == "/s/demo/excluded"
    (row,) = _rows(seeded).values()
    assert row["status"] == "excluded"
    assert row["exclusion_reason"] == "withdrawn by the participant"
    assert (row["exit_path"], row["exit_code"]) == ("withdrawn", "TS-DEMO-RETURNED")
    # a finished session cannot be withdrawn again: the exit page stays
    assert b.post_form("withdraw", {"confirm": "yes"}).headers["location"] == "/s/demo/excluded"


def test_completed_participant_gets_the_code_the_next_steps_and_the_export_says_so(
    bot: Callable[[], Any], seeded: Settings
) -> None:
    b = bot()
    b.start(participant="finisher")
    b.advance_to("done")
    page = b.get("/s/demo/done")
    assert 'id="completion-code">TS-DEMO-2003<' in page.text
    assert 'id="copy-code"' in page.text
    assert "What to do next" in page.text
    (row,) = _rows(seeded).values()
    assert (row["exit_path"], row["exit_code"]) == ("completed", "TS-DEMO-2003")
    in_progress = bot()
    in_progress.start(participant="midway")
    in_progress.advance_to("screening")
    rows = _rows(seeded)
    (mid,) = [r for r in rows.values() if r["status"] == "in_progress"]
    assert mid["exit_path"] is None
    assert mid["exit_code"] is None
    names = [c.name for c in participant_columns(load_study(seeded.study_file))]
    assert {"exit_path", "exit_code"} <= set(names)
