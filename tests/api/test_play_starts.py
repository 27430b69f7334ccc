"""Every press of Play is recorded on the server: a reload during a play counts as a play, the
reloaded page shows the clip as seen (or, by study option, lets it be watched once more,
flagged), and the export counts starts, completions and partial plays per clip."""

from __future__ import annotations

import re
import tomllib
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from fake_clips import fake_stimulus_set

from app.main import create_app
from app.settings import PACKAGED_DEMO_STUDY, Settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.migrate import upgrade_database
from app.storage.models import PlayStart, Study
from app.study.export import participant_rows
from app.study.seeding import seed_study
from app.study.study_file import load_study, parse_study

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient


def _export(settings: Settings) -> dict[str, Any]:
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            (row,) = participant_rows(session, "demo")
            return row
    finally:
        engine.dispose()


def _set_option(settings: Settings, **options: Any) -> None:
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            study = session.get(Study, "demo")
            assert study is not None
            study.config = {**study.config, **options}
            # a new digest, so the per-process cache of parsed definitions sees the change
            study.config_sha256 = parse_study(study.config, source="test").sha256()
            session.commit()
    finally:
        engine.dispose()


def _starts(settings: Settings) -> list[tuple[str, bool]]:
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            return [
                (s.step, s.after_reload) for s in session.query(PlayStart).order_by(PlayStart.id)
            ]
    finally:
        engine.dispose()


def _attr(page: str, name: str) -> str:
    match = re.search(rf'{name}="([^"]*)"', page)
    assert match, name
    return match.group(1)


def _press_play(b: Any, step: str, key: str) -> Any:
    return b.post_json("/api/playback/start", {"clip_id": b.clip_id(step)}, key=key)


def test_a_reload_during_a_play_counts_and_the_clip_shows_as_seen(
    bot: Callable[[], Any], seeded: Settings
) -> None:
    b = bot()
    b.start(participant="reloader")
    b.advance_to("example_walk")
    page = b.get("/s/demo/example_walk").text
    assert (_attr(page, "data-can-play"), _attr(page, "data-watched")) == ("true", "false")
    first = _press_play(b, "example_walk", "start-0001")
    assert first.status_code == 201
    assert first.json()["after_reload"] is False
    assert _press_play(b, "example_walk", "start-0001").json() == first.json()  # a retry
    # the page is reloaded mid-play: no playthrough arrives
    page = b.get("/s/demo/example_walk").text
    assert _attr(page, "data-can-play") == "false"
    assert _attr(page, "data-watched") == "true"
    assert _attr(page, "data-interrupted") == "true"
    again = _press_play(b, "example_walk", "start-0002")
    assert again.status_code == 409
    assert again.json()["type"] == "/problems/replays-not-allowed"
    assert _starts(seeded) == [("example_walk", False)]
    assert b.post_form("example_walk", {}).headers["location"] == "/s/demo/example_bad"
    row = _export(seeded)
    assert row["example_walk_play_starts"] == 1
    assert row["example_walk_completions"] == 0
    assert row["example_walk_partial_plays"] == 1
    assert row["example_walk_frames_drawn"] is None
    assert row["partial_plays"] == 1
    assert row["flag_partial_plays"] is True
    assert row["flag_dropped_frames"] is False


def test_watch_once_flagged_lets_a_reloaded_clip_play_to_the_end_once(
    bot: Callable[[], Any], seeded: Settings
) -> None:
    _set_option(seeded, reload_during_play="watch_once_flagged")
    b = bot()
    b.start(participant="rewatcher")
    b.advance_to("example_walk")
    assert _press_play(b, "example_walk", "start-0001").status_code == 201
    page = b.get("/s/demo/example_walk").text  # reloaded mid-play
    assert _attr(page, "data-can-play") == "true"
    assert _attr(page, "data-interrupted") == "true"
    assert b.post_form("example_walk", {}).status_code == 409  # not seen yet
    second = _press_play(b, "example_walk", "start-0002")
    assert second.status_code == 201
    assert second.json()["after_reload"] is True
    assert b.watch("example_walk").json()["can_continue"] is True
    assert _press_play(b, "example_walk", "start-0003").status_code == 409
    assert _starts(seeded) == [("example_walk", False), ("example_walk", True)]
    row = _export(seeded)
    assert (row["example_walk_play_starts"], row["example_walk_completions"]) == (2, 1)
    assert row["example_walk_partial_plays"] == 1
    assert row["flag_partial_plays"] is True


def test_a_clean_play_is_not_flagged_and_dropped_frames_are(
    bot: Callable[[], Any], seeded: Settings
) -> None:
    b = bot()
    b.start(participant="clean")
    b.advance_to("example_walk")
    assert _press_play(b, "example_walk", "start-0001").status_code == 201
    assert b.watch("example_walk").status_code == 201
    b.post_form("example_walk", {})
    row = _export(seeded)
    assert (row["example_walk_play_starts"], row["example_walk_completions"]) == (1, 1)
    assert row["example_walk_partial_plays"] == 0
    assert row["flag_partial_plays"] is False
    assert row["flag_dropped_frames"] is False
    assert row["dropped_fraction"] == 0.0
    # example_bad: a complete playthrough with 2 of 6 frames dropped (33 % > 10 %)
    assert _press_play(b, "example_bad", "start-0002").status_code == 201
    assert b.watch("example_bad", frames_drawn=4).json()["complete"] is True
    row = _export(seeded)
    assert row["example_bad_frames_dropped"] == 2
    assert row["dropped_fraction"] == pytest.approx(2 / 12)
    assert row["flag_dropped_frames"] is True


def test_play_start_of_another_steps_clip_is_refused(bot: Callable[[], Any]) -> None:
    b = bot()
    b.start(participant="wrong")
    b.advance_to("example_walk")
    walk = b.clip_id("example_walk")
    b.watch("example_walk")
    b.post_form("example_walk", {})
    resp = b.post_json("/api/playback/start", {"clip_id": walk}, key="start-0009")
    assert resp.status_code == 409
    assert resp.json()["type"] == "/problems/wrong-step"
    bad = b.post_json("/api/playback/start", {"clip_id": walk, "extra": 1}, key="start-0010")
    assert bad.status_code == 422


def test_several_pairs_count_every_clip_place_on_its_own(
    settings: Settings, bot_type: type[Any], tmp_path: Path
) -> None:
    """Two pairs: a reload at the second pair's first clip is that clip's partial play, the
    first pair's clip_1 stays clean, and the export names the places (pair2_clip_1_...)."""
    data = tomllib.loads(PACKAGED_DEMO_STUDY.read_text(encoding="utf-8"))
    data.pop("groups")
    data["pairs"] = [
        {"id": pid, "motion": {"kind": "dance", "seed": k, "duration_s": 10.0}}
        for k, pid in enumerate(("walk", "dance"))
    ]
    study_file = tmp_path / "two.toml"
    study_file.write_text(tomli_w.dumps(data), encoding="utf-8")
    settings = settings.model_copy(update={"study_file": study_file})
    upgrade_database(settings)
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            seed_study(
                session,
                settings,
                load_study(study_file),
                source_path=study_file,
                builder=fake_stimulus_set,
            )
        with TestClient(create_app(settings), follow_redirects=False) as client:
            b = bot_type(client)
            b.start(participant="two-pairs")
            b.advance_to("pair2-clip_1")
            assert _press_play(b, "pair2-clip_1", "start-0001").status_code == 201
            page = b.get("/s/demo/pair2-clip_1").text  # reloaded mid-play
            assert (_attr(page, "data-can-play"), _attr(page, "data-interrupted")) == (
                "false",
                "true",
            )
            assert (
                b.post_form("pair2-clip_1", {})
                .headers["location"]
                .endswith("pair2-questionnaire_1")
            )
        with make_sessionmaker(engine)() as session:
            (row,) = participant_rows(session, "demo")
    finally:
        engine.dispose()
    assert (row["clip_1_play_starts"], row["clip_1_completions"]) == (0, 1)
    assert row["clip_1_partial_plays"] == 0
    assert (row["pair2_clip_1_play_starts"], row["pair2_clip_1_completions"]) == (1, 0)
    assert row["pair2_clip_1_partial_plays"] == 1
    assert row["pair2_clip_2_plays"] == 0
    assert row["partial_plays"] == 1
    assert row["flag_partial_plays"] is True
